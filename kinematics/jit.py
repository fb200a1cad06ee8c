"""Compiled kernels: the one place that says how they are compiled.

The hot loops of the library (number parsing and formatting, the angle kernel, the model's
placement in the lab, the segment lengths of the quality checks) are compiled to machine
code with numba. :func:`kernel` applies the same options to all of
them: no Python objects inside (``nopython``), the GIL released so that web workers can
run kernels in threads, numpy's error model (a division by zero gives inf or NaN, as in
array code, instead of raising), and the compiled code cached on disk, so only the first
run after an install pays the compilation (a few seconds; :mod:`kinematics.warmup`).

The cache goes to ``NUMBA_CACHE_DIR`` when it is set, else next to the modules, else to the
user's cache folder. Where none of them can be written (a read-only install run by a user
without a home, say), numba refuses to cache at all; the kernels are then compiled in
memory by every process, with a warning, rather than the library failing to import.

A kernel found in the cache is loaded without numba's compiler (:class:`_LoadingCache`):
numba installs its typing and lowering registries before every cache lookup, which is most
of a new process's start-up (0.3-0.5 s of CPU: hundreds of templates, and imports of
``scipy.linalg`` for its BLAS probe and of ``cffi``) and which only a compilation needs.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any, TypeVar

import numba
from numba.core import entrypoints
from numba.core.caching import FunctionCache
from numba.core.dispatcher import Dispatcher
from numba.core.runtime import rtsys

F = TypeVar("F", bound=Callable[..., Any])

_OPTIONS: dict[str, Any] = {"nogil": True, "error_model": "numpy"}
_warned = False


class _LoadingCache(FunctionCache):
    """numba's disk cache of one kernel, loading its machine code without the registries.

    numba's own ``load_overload`` installs the typing and lowering registries first (it
    cannot know whether a miss will follow). A hit needs only what the machine code calls:
    numba's C helpers and math functions, registered with the target context, and the
    runtime (NRT, for arrays a kernel allocates), initialised here. A miss returns None;
    numba then compiles, and its compiler installs the registries itself. Kernels with
    object-mode blocks, the one kind whose cached code calls back into the compiler, are
    not cached by numba at all, and the library has none.
    """

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)


#: Whether this numba has the internals :class:`_LoadingCache` relies on (a dispatcher's
#: ``_cache`` and the cache's ``_load_overload``, as in numba 0.60 to 0.68); where it has
#: not, numba's own cache is used: the same machine code, loaded more slowly.
FAST_LOADING = all(
    hasattr(FunctionCache, name) for name in ("_load_overload", "_guard_against_spurious_io_errors")
)


def _dispatcher(fn: F, cache: bool) -> F:
    if cache and not FAST_LOADING:
        return numba.njit(cache=True, **_OPTIONS)(fn)  # type: ignore[no-any-return]
    dispatcher = numba.njit(**_OPTIONS)(fn)
    if not cache or not isinstance(dispatcher, Dispatcher):  # not with NUMBA_DISABLE_JIT
        return dispatcher  # type: ignore[no-any-return]
    if not hasattr(dispatcher, "_cache"):  # no cache to replace: numba's own, then
        return numba.njit(cache=True, **_OPTIONS)(fn)  # type: ignore[no-any-return]
    # numba.njit(cache=True), with this cache in place of numba's FunctionCache
    dispatcher._cache = _LoadingCache(fn)  # type: ignore[attr-defined]
    return dispatcher  # type: ignore[return-value]


def _compile(fn: F, *signature: Any) -> F:
    global _warned
    try:
        dispatcher = _dispatcher(fn, cache=True)
    except RuntimeError as exc:  # numba: "cannot cache function ...: no locator available"
        if "cannot cache" not in str(exc):
            raise
        if not _warned:
            _warned = True
            warnings.warn(
                "kinematics: no writable folder for numba's cache (set NUMBA_CACHE_DIR); "
                "compiling the kernels in memory, which costs a few seconds in every process",
                RuntimeWarning,
                stacklevel=3,
            )
        dispatcher = _dispatcher(fn, cache=False)
    if signature and isinstance(dispatcher, Dispatcher):
        # numba.njit(signature): this one signature, compiled or loaded now, and no other.
        dispatcher.compile(*signature)
        dispatcher.disable_compile()
    return dispatcher


def prepare_dispatch() -> None:
    """Run now the set-up numba does before the first call of a kernel typed at its call:
    loading its extensions' entry points, a scan of every installed package's metadata
    (10-30 ms), done once per process. A caller with idle time (the command line, waiting
    for its inputs to be parsed on another thread) takes it off the first call's path."""
    entrypoints.init_all()


#: The numba type of read-only bytes as a uint8 array (``np.frombuffer`` of ``bytes``), for
#: kernels typed at import that read text.
READONLY_BYTES = numba.types.Array(numba.uint8, 1, "C", readonly=True)


def kernel(fn: F) -> F:
    """Compile ``fn`` with the library's options (see the module docstring)."""
    return _compile(fn)


def typed_kernel(signature: Any) -> Callable[[F], F]:
    """:func:`kernel` with an explicit signature, compiled (or loaded from the cache) at import.

    For kernels whose arguments numba would otherwise type differently from call to call,
    such as a tuple of arrays some of which are contiguous and some strided views; and for
    kernels whose loading should not wait for their first call (the parser's, run on the
    command line's reading thread while the main thread loads the rest; the writers').
    A signature that is a tuple of argument types leaves the return type to numba.
    """

    def wrap(fn: F) -> F:
        return _compile(fn, signature)

    return wrap
