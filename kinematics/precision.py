"""The precision at which angles leave the library: one value per number.

Every writer prints angles with :data:`ANGLE_DECIMALS` decimals (0.0001 degree, far below
what markers resolve). Anything computed *from* the angles that are written (the placement of
the OpenSim model in the lab, the stored copy of a run, its summaries) starts from those same
printed numbers, :func:`round_values` of the computed ones, so that a result gives the same
number in every file and export whichever route wrote it.
"""

from __future__ import annotations

import numpy as np

ANGLE_DECIMALS = 4  # decimals of every angle the library writes


def round_values(values: np.ndarray, decimals: int = ANGLE_DECIMALS) -> np.ndarray:
    """``values`` (any shape) rounded to ``decimals`` decimals as the writers print them.

    Each result is the float64 nearest to ``f"{x:.{decimals}f}"``, so printing it with that
    many decimals gives the same text as printing ``x``, and rounding it again changes
    nothing. NaN stays NaN; the input is not changed.

    ``np.round`` alone rounds the float product ``x * 10**decimals``, which can land on the
    other side of a half than the exact decimal rounding of ``x``; the few cells within a hair
    of a half are rounded from their exact value instead.
    """
    v = np.asarray(values, dtype=np.float64)
    scale = 10.0**decimals
    scaled = v * scale
    out = np.rint(scaled) / scale
    with np.errstate(invalid="ignore"):
        near_half = np.abs(np.abs(scaled - np.trunc(scaled)) - 0.5) < 1e-6
    where = np.nonzero(near_half)  # (the array may be in any memory order)
    out[where] = [float(f"{x:.{decimals}f}") for x in v[where]]
    return out
