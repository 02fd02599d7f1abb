"""Stopping a run on Ctrl-C (SIGINT) or SIGTERM at a safe point, serial or parallel.

A peel runs inside one compiled call (:func:`peelshape.solve.driver.run_peel`) that Python's
signal handlers cannot enter: a handler that raised there would surface as numba's
``SystemError ... returned a result with an exception set`` (counted as a defect of the
program), and a long peel would not notice the signal until it ended. So, while
:func:`stop_on_signals` is active (the CLI's ``main``):

- a signal sets :data:`STOP` (its number), the flag the compiled peel reads before every load
  step; the peel releases the GIL, so a watcher thread, woken through
  :func:`signal.set_wakeup_fd` the moment the signal arrives, sets the flag while the main
  thread is still in compiled code, and the peel returns within one load step;
- outside a peel the handler raises at once (:class:`Terminated` for SIGTERM, else
  :class:`KeyboardInterrupt`); inside one (:func:`peeling`) it only sets the flag, and
  :func:`raise_if_stopped` raises when the peel has returned.

Either way the run leaves through the same ``KeyboardInterrupt`` as the process pool's parent
(the checkpoint of the last generation kept, the resume hint printed). Without
:func:`stop_on_signals` nothing here is installed and :data:`STOP` stays 0.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading

import numpy as np

__all__ = ["STOP", "Terminated", "stop_on_signals", "peeling", "raise_if_stopped",
           "stop_requested"]

#: The stop flag the compiled peel reads between load steps: 0 runs on, else the signal's
#: number. One element, passed to the kernel as an argument (a global array would be frozen
#: into the compiled code as a constant).
STOP = np.zeros(1, np.int64)

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_depth = [0]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like the KeyboardInterrupt of a Ctrl-C."""


def _interrupt(signum):
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def stop_requested():
    """The number of the signal that asked to stop, or 0."""
    return int(STOP[0])


def raise_if_stopped():
    """Raise :class:`Terminated` / :class:`KeyboardInterrupt` if a stop was asked for."""
    signum = int(STOP[0])
    if signum:
        raise _interrupt(signum)


@contextlib.contextmanager
def peeling():
    """The block runs compiled code: a signal only sets :data:`STOP` meanwhile."""
    _depth[0] += 1
    try:
        yield
    finally:
        _depth[0] -= 1


def _handler(signum, frame):
    STOP[0] = signum
    if not _depth[0]:
        raise _interrupt(signum)


def _watch(fd):
    """Watcher thread: every signal byte written to ``fd`` sets :data:`STOP` at once."""
    while True:
        try:
            data = os.read(fd, 64)
        except OSError:
            data = b""
        if not data:
            os.close(fd)
            return
        for signum in data:
            if signum in _SIGNALS:
                STOP[0] = signum


@contextlib.contextmanager
def stop_on_signals():
    """SIGINT and SIGTERM stop the run at a safe point inside the block (module docstring).

    Installs the handlers and the wake-up watcher (main thread only), resets :data:`STOP` on
    entry and exit and restores the previous handlers.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in _SIGNALS}
    r, w = os.pipe()
    os.set_blocking(w, False)
    old_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    threading.Thread(target=_watch, args=(r,), name="peelshape-signal-watch",
                     daemon=True).start()
    STOP[0] = 0
    try:
        yield
    finally:
        signal.set_wakeup_fd(old_fd)
        for s, h in previous.items():
            signal.signal(s, h)
        os.close(w)     # the watcher's read returns b"" and it ends
        STOP[0] = 0
