"""Damaged and hostile C3D files, made from a good one (shared by the C3D tests)."""

from __future__ import annotations

import random
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "data"
PC_INT = DATA / "c3d_org" / "sample02_pc_int.c3d"  # 36 points, 16 analog channels, 89 frames


def random_c3d(path: Path, size: int = 20_000, seed: int = 0) -> Path:
    """The bytes ``02 50`` then random bytes: a header that points at random parameters."""
    rng = random.Random(seed)
    path.write_bytes(b"\x02\x50" + rng.randbytes(size - 2))
    return path


def replaced(path: Path, old: bytes, new: bytes, source: Path = PC_INT) -> Path:
    """A copy of ``source`` with the one occurrence of ``old`` replaced by ``new``."""
    raw = source.read_bytes()
    assert raw.count(old) == 1 and len(old) == len(new)
    path.write_bytes(raw.replace(old, new))
    return path


def with_point_units(path: Path, units: bytes) -> Path:
    """A copy of the Intel integer sample with ``POINT:UNITS`` (4 characters) set to ``units``."""
    assert len(units) == 4
    record = b"\x05\x01UNITS"  # name length 5, group 1 (POINT)
    raw = bytearray(PC_INT.read_bytes())
    at = raw.index(record) + len(record) + 2 + 3  # offset (2), type, dims count, dim
    assert raw[at : at + 4] == b"mm  "
    raw[at : at + 4] = units
    path.write_bytes(bytes(raw))
    return path
