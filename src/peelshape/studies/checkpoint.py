"""Checkpoints of a running optimisation: one dill file, replaced atomically every generation.

The file holds the whole pymoo algorithm (its problem without the runner, its population, its
``random_state`` and, for :class:`~peelshape.algorithms.cmaes.CMAES`, the ``cma`` strategy with
its sampler) and the run's own log, between two ``algorithm.next()`` calls. It is written to a
temporary file in the same folder, flushed and fsynced, then moved over the old one with
:func:`os.replace`: a process killed at any moment (even SIGKILL inside the write) leaves
either the previous or the new checkpoint, never a torn one.

The checkpoint it replaces stays as ``checkpoint.pkl.prev`` (a hard link, so that the
checkpoint's name always holds a whole file): a checkpoint damaged afterwards (a full disk, a
copy cut short) can be replaced by the previous generation's, as the error of
:func:`load_checkpoint` says.

A checkpoint is a cache of the run, not a result (git ignores it): the last one stays when the
run has finished, so that the run can be extended to more generations. Files are written with
the permissions the umask gives (as ``open`` would), not the temporary file's 0600.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import dill

__all__ = ["CHECKPOINT_NAME", "PREVIOUS_SUFFIX", "FORMAT", "write_atomic", "write_text_atomic",
           "save_checkpoint", "load_checkpoint"]

#: File name of the checkpoint inside a run folder.
CHECKPOINT_NAME = "checkpoint.pkl"
#: The checkpoint a save replaced is kept under the checkpoint's name with this suffix.
PREVIOUS_SUFFIX = ".prev"

#: Format version stored in every checkpoint (a change makes old checkpoints unreadable).
FORMAT = 1


def _umask():
    """The process umask (read from /proc where possible: setting it is not thread-safe)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomic(path, data, keep_previous=False):
    """Write ``data`` (bytes) to ``path`` atomically (temporary file + ``os.replace``).

    The file gets the permissions of a plain ``open(path, "w")``: ``0o666`` less the umask
    (the temporary file's private 0600 would otherwise stay). With ``keep_previous`` the file
    it replaces stays as ``path + PREVIOUS_SUFFIX``.

    Raises
    ------
    OSError
        Naming ``path`` (never the temporary file) and what went wrong.
    """
    path = Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if keep_previous and path.exists():
            _keep_previous(path)
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        if isinstance(exc, OSError):
            raise type(exc)(exc.errno, f"cannot write the file ({exc.strerror})",
                            str(path)) from None
        raise


def _keep_previous(path):
    """``path`` also under ``path + PREVIOUS_SUFFIX`` (atomically; a hard link where the file
    system has them, else a copy), so that ``path`` itself is never missing."""
    prev = path.with_name(path.name + PREVIOUS_SUFFIX)
    tmp = path.with_name(f".{prev.name}.tmp")
    try:
        os.link(path, tmp)
    except OSError:
        import shutil

        shutil.copyfile(path, tmp)
    os.replace(tmp, prev)


def write_text_atomic(path, text):
    """:func:`write_atomic` for text (UTF-8)."""
    write_atomic(path, text.encode("utf-8"))


def save_checkpoint(path, state):
    """Pickle ``state`` (a dict) with dill and write it atomically to ``path``."""
    write_atomic(path, dill.dumps({"format": FORMAT, **state}, protocol=dill.HIGHEST_PROTOCOL),
                 keep_previous=True)


def load_checkpoint(path):
    """Read a checkpoint written by :func:`save_checkpoint`.

    Raises
    ------
    ValueError
        If the file is not a readable checkpoint of this format.
    """
    try:
        with open(path, "rb") as f:
            state = dill.load(f)
    except Exception as exc:  # noqa: BLE001 - any unpickling problem means: unusable
        prev = Path(path).with_name(Path(path).name + PREVIOUS_SUFFIX)
        advice = (f"the previous generation's checkpoint is kept: `mv {prev} {path}` and "
                  "--resume again continues from there" if prev.exists() and prev.stat().st_size
                  else "start the run afresh in another --out")
        raise ValueError(f"{path}: not a readable checkpoint ({type(exc).__name__}: {exc}); "
                         f"{advice}") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{path}: checkpoint of another format (expected format {FORMAT})")
    return state
