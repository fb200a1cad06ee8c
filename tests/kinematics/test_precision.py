"""The rounding kernel against the array expression it compiles, cell for cell."""

from __future__ import annotations

import numpy as np
import pytest

from kinematics.precision import round_values


def numpy_round_values(values, decimals):
    """round_values written with numpy's array operations (the statement the kernel follows)."""
    v = np.asarray(values, dtype=np.float64)
    scale = 10.0**decimals
    scaled = v * scale
    out = np.rint(scaled) / scale
    with np.errstate(invalid="ignore"):
        near_half = np.abs(np.abs(scaled - np.trunc(scaled)) - 0.5) < 1e-6
    where = np.nonzero(near_half)
    out[where] = [float(f"{x:.{decimals}f}") for x in v[where]]
    return out


def _table() -> np.ndarray:
    rng = np.random.default_rng(11)
    x = rng.uniform(-400.0, 400.0, (3000, 12))
    x[::5, 2] = np.round(x[::5, 2], 5)  # halves at 4 decimals, either side after the product
    x[::3, 7] = np.round(x[::3, 7], 1) + 0.05  # halves at 1 decimal
    x[4] = [np.nan, np.inf, -np.inf, -0.0, 0.0, 1e300, -1e-300, 2.00005, -0.00005, 0.00015,
            -0.5, 2.5]  # fmt: skip
    return x


@pytest.mark.parametrize("decimals", [0, 1, 4, 6])
@pytest.mark.parametrize("layout", ["rows", "columns", "strided", "transposed", "one column"])
def test_the_kernel_gives_the_numpy_expression_in_every_memory_layout(decimals, layout):
    x = _table()
    values = {
        "rows": x,
        "columns": np.asfortranarray(x),
        "strided": x[::2, ::3],
        "transposed": x.T,
        "one column": x[:, 2],
    }[layout]
    got = round_values(values, decimals)
    want = numpy_round_values(values, decimals)
    assert got.shape == want.shape
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))  # -0.0 stays -0.0


def test_the_input_is_left_as_it_was():
    x = _table()
    before = x.copy()
    round_values(x)
    np.testing.assert_array_equal(x, before)
