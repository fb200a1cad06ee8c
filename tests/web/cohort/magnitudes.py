"""Summary values of every magnitude, for the tests of how exports print numbers."""

from __future__ import annotations

import numpy as np

from ujiweb.processing.models import AngleSummary, TrialResult


def set_means(result: TrialResult, seed: int) -> list[float]:
    """Give the first summaries of ``result`` means of every magnitude (tiny, huge, -0.0,
    the notation's edges, random ones) and no SD; the means, in the rows' id order."""
    rng = np.random.default_rng(seed)
    values = [3e-05, -1.5e-06, 1e-06, 9.99e-07, 2.5e-07, 1e-300, 5e-324, 0.1 + 0.2, -0.0]
    values += [1e-4, 123456789.123, 9999999999.5, 180.0, -179.9999]
    values += (rng.uniform(-9, 9, 40) * 10.0 ** rng.integers(-12, 9, 40)).tolist()
    rows = list(AngleSummary.objects.filter(trial_result=result).order_by("id")[: len(values)])
    for row, v in zip(rows, values, strict=True):
        row.mean, row.sd = v, None
    AngleSummary.objects.bulk_update(rows, ["mean", "sd"])
    return values
