"""The angle table of a task as CSV: every angle, with its fill flags.

Header ``frame,time,<name>...,<name>_filled...,quality_flag``; one row per frame. Angles in
degrees with a fixed number of decimals, an empty cell where an angle is missing; fill flags
1 where the angle uses a gap-filled marker sample, else 0. ``quality_flag`` is the frame's
quality flag (:mod:`kinematics.quality.taskcheck`): 0 where nothing was found, else the sum
of 1 (a segment length off), 2 (two markers exchanged), 4 (a ghost or jumping marker) and
8 (an angle beyond its physiological range).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kinematics.errors import KinematicsInputError
from kinematics.io._common import PathLike
from kinematics.io.fastfmt import iter_table, write_text

if TYPE_CHECKING:
    from kinematics.results import AngleTable

__all__ = ["write_angles_csv"]


def write_angles_csv(path: PathLike, table: AngleTable, *, decimals: int = 4) -> Path:
    """Write an angle table as CSV.

    Parameters
    ----------
    path : str or path-like
        Output file.
    table : AngleTable
        Frames (n_frames,), time (n_frames,), values and filled (n_frames, n_angles).
    decimals : int
        Decimals of the angles (the time has 6).

    Returns
    -------
    Path
        The file written.
    """
    out = Path(path)
    n, k = np.shape(table.values)
    if np.shape(table.filled) != (n, k) or len(table.names) != k or table.frames.shape != (n,):
        raise KinematicsInputError(
            f"{out.name}: angle table of {len(table.names)} names, values {np.shape(table.values)},"
            f" filled {np.shape(table.filled)} and {table.frames.shape[0]} frames do not match"
        )
    flags = np.zeros(n, dtype=np.uint8) if table.flags is None else table.flags
    header = ",".join(
        ["frame", "time", *table.names, *(f"{a}_filled" for a in table.names), "quality_flag"]
    )
    rows = iter_table(
        [
            (table.frames, 0),
            (table.time, 6),
            (table.values, decimals),
            (table.filled, 0),
            (flags, 0),
        ],
        sep=",",
    )
    return write_text(out, header + "\n", rows)
