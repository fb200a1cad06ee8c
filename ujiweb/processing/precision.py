"""One value per number: the precision at which angles are stored, written and exported.

The library computes angles in float64. Left as they are, each output would round them its
own way: the bundle's CSV and ``.mot`` print 4 decimals of the float64 value, while a float32
copy printed with 4 decimals differs from it in the 4th decimal whenever the float32 lies
across a rounding boundary. So a run rounds every angle sample to :data:`DECIMALS` decimals
(0.0001 degree, far below what markers resolve) once, right after computing it, and
everything downstream reads those numbers:

- the bundle (``.mot``, ``_angles.csv``), written by the library from the rounded table,
  prints them with 4 decimals: the exact text of each stored value;
- the angle archive keeps them as float64 (format 2), so the API's JSON and CSV print the
  same text, and Parquet carries the same float64;
- the summaries are computed from them (minimum and maximum are stored samples; mean, SD
  and percentiles are kept as computed, in float64, and printed with the shortest text that
  reads back as the same float64).

Results computed before this rule (archive format 1, float32) keep their numbers.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from kinematics.pipeline import SessionResult

DECIMALS = 4


def round_values(values: np.ndarray) -> np.ndarray:
    """``values`` (any shape) rounded to :data:`DECIMALS` decimals as the writers print them:
    each result is the float64 nearest to ``f"{x:.4f}"``, so printing it with 4 decimals
    gives the same text as printing ``x``.

    ``np.round`` alone rounds the float product ``x * 10**4``, which can land on the other
    side of a half than the exact decimal rounding of ``x``; the few cells within a hair of
    a half are rounded from their exact value instead.
    """
    v = np.asarray(values, dtype=np.float64)
    scale = 10.0**DECIMALS
    scaled = v * scale
    out = np.rint(scaled) / scale
    with np.errstate(invalid="ignore"):
        near_half = np.abs(np.abs(scaled - np.trunc(scaled)) - 0.5) < 1e-6
    where = np.nonzero(near_half)  # (the array may be in any memory order)
    out[where] = [float(f"{x:.{DECIMALS}f}") for x in v[where]]
    return out


def rounded(result: SessionResult) -> SessionResult:
    """``result`` with every task's angle values rounded to :data:`DECIMALS` decimals (NaN
    stays NaN); the input is not changed."""
    tasks = tuple(
        dataclasses.replace(
            task,
            angles=dataclasses.replace(task.angles, values=round_values(task.angles.values)),
        )
        for task in result.tasks
    )
    return dataclasses.replace(result, tasks=tasks)
