"""The vectorised formatter writes exactly what Python's format writes."""

from __future__ import annotations

import numpy as np
import pytest

from kinematics.io.fastfmt import format_table


def python_text(blocks, sep=",", newline="\n", nan=""):  # type: ignore[no-untyped-def]
    mats = [np.asarray(v, float).reshape(len(v), -1) for v, _ in blocks]
    rows = []
    for r in range(mats[0].shape[0]):
        cells = [
            nan if np.isnan(x) else f"{x:.{d}f}"
            for m, (_, d) in zip(mats, blocks, strict=True)
            for x in m[r]
        ]
        rows.append(sep.join(cells) + newline)
    return "".join(rows).encode()


@pytest.mark.parametrize("decimals", [0, 1, 3, 4, 6, 9])
def test_it_matches_python_on_random_values(decimals: int) -> None:
    rng = np.random.default_rng(decimals)
    values = np.concatenate(
        [
            rng.normal(0, 1000, (200, 4)),  # markers in mm
            rng.normal(0, 1, (200, 4)) * 10.0 ** rng.integers(-12, 5, (200, 4)),  # small and large
            np.round(rng.normal(0, 50, (200, 4)), decimals) + 0.5 * 10.0**-decimals,  # near ties
        ],
        axis=1,
    )
    values[rng.random(values.shape) < 0.05] = np.nan
    blocks = [(np.arange(200) + 695, 0), (values, decimals)]
    assert format_table(blocks) == python_text(blocks)


def test_it_matches_python_on_edge_values() -> None:
    values = np.array(
        [0.0, -0.0, 0.5, 1.5, 2.5, -2.5, 0.125, 0.375, 2.675, 1.005, 9.9995, -9.9995, 999.99999,
         1e-300, -1e-300, 123456789.123, -98765.4321, 0.0049999999, np.nan, 7.0]
    )  # fmt: skip
    for d in (0, 2, 3, 4):
        blocks = [(values, d)]
        assert format_table(blocks, sep="\t", nan="NaN") == python_text(blocks, "\t", "\n", "NaN")


def test_it_writes_infinities_like_python() -> None:
    values = np.array([[np.inf, -np.inf, 1.25]])
    assert format_table([(values, 2)]) == b"inf,-inf,1.25\n"


def test_it_joins_blocks_with_the_separator_and_ends_rows_with_the_newline() -> None:
    text = format_table([(np.array([1, 2]), 0), (np.array([[0.5, np.nan], [-1.0, 2.0]]), 1)],
                        sep="\t", newline="\r\n", nan="NaN")  # fmt: skip
    assert text == b"1\t0.5\tNaN\r\n2\t-1.0\t2.0\r\n"


def test_it_writes_empty_cells_for_nan_by_default() -> None:
    assert format_table([(np.array([[np.nan, np.nan]]), 3)]) == b",\n"


def test_it_refuses_values_it_cannot_write_exactly() -> None:
    with pytest.raises(ValueError, match="more than 16 digits"):
        format_table([(np.array([1e12]), 6)])
    with pytest.raises(ValueError, match="different numbers of rows"):
        format_table([(np.zeros(2), 1), (np.zeros(3), 1)])


@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_it_writes_blocks_of_single_digits_anywhere_in_the_row(newline: str) -> None:
    rng = np.random.default_rng(7)
    flags = rng.integers(0, 2, (50, 6)).astype(float)
    values = rng.normal(0, 30, (50, 3))
    values[3, 1] = np.nan
    for blocks in (
        [(np.arange(50), 0), (values, 4), (flags, 0)],  # flags last
        [(flags, 0), (values, 2), (flags[:, :1], 0), (values, 1)],  # first and in the middle
        [(flags, 0)],  # nothing else
    ):
        got = format_table(blocks, sep=",", newline=newline)
        assert got == python_text(blocks, ",", newline)


def test_it_keeps_the_sign_of_negative_zero_in_integer_columns() -> None:
    assert format_table([(np.array([[0.0, -0.0, 1.0]]), 0)]) == b"0,-0,1\n"


def test_it_writes_columns_with_only_missing_or_tied_values() -> None:
    blocks = [(np.array([np.nan, np.nan, 0.5, 2.5]), 0), (np.array([np.nan, 0.125, 0.375, 1.0]), 2)]
    assert format_table(blocks) == python_text(blocks)


@pytest.mark.parametrize("decimals", [0, 2, 4, 5])
def test_it_rounds_values_of_one_more_decimal_as_python_does(decimals: int) -> None:
    # 465.56845 written with 4 decimals: every product lies next to a half, and only the
    # exact binary value of the double tells which way it rounds
    rng = np.random.default_rng(decimals)
    values = np.round(rng.normal(0, 1000, (3000, 3)), decimals + 1)
    blocks = [(values, decimals)]
    assert format_table(blocks) == python_text(blocks)
