"""The precision at which angles leave the library: one value per number.

Every writer prints angles with :data:`ANGLE_DECIMALS` decimals (0.0001 degree, far below
what markers resolve). Anything computed *from* the angles that are written (the placement of
the OpenSim model in the lab, the stored copy of a run, its summaries) starts from those same
printed numbers, :func:`round_values` of the computed ones, so that a result gives the same
number in every file and export whichever route wrote it.
"""

from __future__ import annotations

import numpy as np

from kinematics.jit import kernel

ANGLE_DECIMALS = 4  # decimals of every angle the library writes


def round_values(values: np.ndarray, decimals: int = ANGLE_DECIMALS) -> np.ndarray:
    """``values`` (any shape) rounded to ``decimals`` decimals as the writers print them.

    Each result is the float64 nearest to ``f"{x:.{decimals}f}"``, so printing it with that
    many decimals gives the same text as printing ``x``, and rounding it again changes
    nothing. NaN stays NaN; the input is not changed.

    ``np.round`` alone rounds the float product ``x * 10**decimals``, which can land on the
    other side of a half than the exact decimal rounding of ``x``; the few cells within a hair
    of a half are rounded from their exact value instead.

    The array arithmetic is that of :func:`_round_scaled`, in one compiled pass (a task's
    table holds millions of cells, and numpy's passes would each allocate a table).
    """
    v = np.asarray(values, dtype=np.float64)
    if not (v.flags.c_contiguous or v.flags.f_contiguous):
        v = np.ascontiguousarray(v)
    out = np.empty_like(v)  # the memory order of v: both flatten to views in one order
    flat_in, flat_out = v.ravel(order="K"), out.ravel(order="K")
    near_half = np.empty(flat_in.shape, dtype=bool)
    _round_scaled(flat_in, 10.0**decimals, flat_out, near_half)
    where = np.flatnonzero(near_half)
    flat_out[where] = [float(f"{x:.{decimals}f}") for x in flat_in[where]]
    return out


@kernel
def _round_scaled(v, scale, out, near_half):  # type: ignore[no-untyped-def]
    """``out = rint(v * scale) / scale``, and whether ``v * scale`` is within 1e-6 of a half.

    Element by element the operations of the array expression ``np.rint(v * scale) /
    scale`` and ``abs(abs(s - trunc(s)) - 0.5) < 1e-6`` with ``s = v * scale``, each one
    correctly rounded, so the results are those numpy gives (a test holds them to it).
    """
    for i in range(v.shape[0]):
        s = v[i] * scale
        out[i] = np.rint(s) / scale
        near_half[i] = abs(abs(s - np.trunc(s)) - 0.5) < 1e-6
