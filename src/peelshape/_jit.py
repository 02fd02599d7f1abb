"""The one way peelshape compiles: :func:`kernel`, numba's ``njit`` with an on-disk cache
keyed on the content of everything that is compiled.

numba checks a cached function against its own source file only.  A driver compiled in
``solve/`` inlines the kernels of ``fem/``, so an edit there (or of a constant imported from
there) would leave the cached driver on the old code.  Every function compiled through
:func:`kernel` is therefore cached under a stamp that hashes all the source files of
:data:`COMPILED_PACKAGES` (and this file): a change to any of them recompiles all of them,
and nothing has to be deleted by hand.  The cache goes where numba would put it:
``NUMBA_CACHE_DIR`` when set, else the package's ``__pycache__`` when writable, else the
user-wide cache directory (read-only installs).  Nothing here deletes files.

One specialisation per kernel: numba compiles a kernel called from another kernel once per
distinct argument type, and a constant argument (``True``, ``0``, ``k = 3``) is typed as a
literal, so a kernel called with ``True`` here and a flag there was compiled twice, with all
it calls (the first run compiled ``assemble`` twice, ``_p_derivative`` seven times). The
dispatchers of :func:`kernel` type such arguments by their plain type (:class:`_Dispatcher`),
which cut the first run's compile by about a third (82 to 55 s on one core; the README's
performance table, benchmarks/first_run.py).

Compiler settings, the same for every kernel: no floating-point licences (``fastmath``: with
fused multiply-adds the rounding depended on how a process specialised a function, and
results differed in the last bit between a serial and a parallel run), and numpy's error
model (a division by zero gives inf / nan, which the drivers treat as a failed step, instead
of raising out of a peel).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba import njit, types
from numba.core import caching
from numba.core.registry import CPUDispatcher

_ROOT = Path(__file__).resolve().parent
#: Sub-packages whose modules hold compiled code (every ``.py`` file in them is hashed).
COMPILED_PACKAGES = ("fem", "solve")


def _compiled_files():
    files = [_ROOT / "_jit.py"]
    for pkg in COMPILED_PACKAGES:
        files += sorted((_ROOT / pkg).glob("*.py"))
    return files


def source_stamp():
    """SHA-256 of the content of every compiled source file (hex)."""
    h = hashlib.sha256()
    for f in _compiled_files():
        h.update(f.relative_to(_ROOT).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()


_STAMP = source_stamp()
_FILES = {str(f) for f in _compiled_files()}


def _locator(base):
    """A subclass of numba's locator ``base`` that serves only peelshape's compiled files
    and stamps them with :data:`_STAMP`."""

    class Locator(base):
        def get_source_stamp(self):
            return _STAMP

        @classmethod
        def from_function(cls, py_func, py_file):
            if str(Path(py_file).resolve()) not in _FILES:
                return None
            return super().from_function(py_func, py_file)

    Locator.__name__ = Locator.__qualname__ = "Peelshape" + base.__name__.lstrip("_")
    return Locator


def _install():
    names = ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")
    bases = [getattr(caching, n, None) or getattr(caching, "_" + n) for n in names]
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    if any(getattr(c, "_peelshape", False) for c in impl._locator_classes):
        return
    ours = [_locator(b) for b in bases]
    for c in ours:
        c._peelshape = True
    impl._locator_classes = ours + list(impl._locator_classes)


_install()


class _Dispatcher(CPUDispatcher):
    """numba's dispatcher, but a call from compiled code is typed with plain (not literal)
    argument types: one specialisation per kernel, not one per constant (module docstring).
    No kernel of peelshape needs a literal argument (a tuple indexed by an argument would)."""

    def get_call_template(self, args, kws):
        args = tuple(types.unliteral(a) for a in args)
        kws = {k: types.unliteral(v) for k, v in kws.items()}
        return super().get_call_template(args, kws)


def _plain(dispatcher):
    if type(dispatcher) is CPUDispatcher:
        dispatcher.__class__ = _Dispatcher
    return dispatcher


def kernel(*args, **options):
    """``numba.njit`` with peelshape's settings (cached, no fastmath, numpy error model, one
    specialisation per kernel: :class:`_Dispatcher`).

    Use as ``@kernel`` or ``@kernel(inline="always")``.
    """
    settings = dict(cache=True, fastmath=False, error_model="numpy")
    settings.update(options)
    if args and callable(args[0]):
        return _plain(njit(**settings)(args[0]))
    decorate = njit(*args, **settings)
    return lambda f: _plain(decorate(f))
