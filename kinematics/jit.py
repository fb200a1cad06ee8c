"""Compiled kernels: the one place that says how they are compiled.

The hot loops of the library (number parsing and formatting, the angle kernel) are
compiled to machine code with numba. :func:`kernel` applies the same options to all of
them: no Python objects inside (``nopython``), the GIL released so that web workers can
run kernels in threads, numpy's error model (a division by zero gives inf or NaN, as in
array code, instead of raising), and the compiled code cached on disk, so only the first
run after an install pays the compilation (a few seconds).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])


def kernel(fn: F) -> F:
    """Compile ``fn`` with the library's options (see the module docstring)."""
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)  # type: ignore[return-value]


def typed_kernel(signature: Any) -> Callable[[F], F]:
    """:func:`kernel` with an explicit signature, compiled (or loaded from the cache) at import.

    For kernels whose arguments numba would otherwise type differently from call to call,
    such as a tuple of arrays some of which are contiguous and some strided views.
    """

    def wrap(fn: F) -> F:
        return numba.njit(signature, cache=True, nogil=True, error_model="numpy")(fn)  # type: ignore[return-value]

    return wrap
