"""Readers the bounded-reader tests run in the child process (by ``module:function``)."""

from __future__ import annotations

import ctypes


def ezc3d_unchecked(path: str, name: str | None = None) -> object:
    """ezc3d on the file as it is, without the library's checks: crashes on some files."""
    import ezc3d

    return ezc3d.c3d(path)


def segfault(path: str, name: str | None = None) -> object:
    return ctypes.string_at(0)  # reads address 0


def allocate(path: str, name: str | None = None) -> object:
    return bytearray(64 << 30)


def spin(path: str, name: str | None = None) -> object:
    n = 0
    while True:
        n += 1
