"""The compiled formatter writes exactly what Python's format writes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinematics.io.fastfmt import MAX_DIGITS, format_table, iter_table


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


def cell(x: float, d: int, nan: str = "") -> str:
    return nan if np.isnan(x) else f"{x:.{d}f}"


@pytest.mark.parametrize("decimals", range(16))
def test_it_matches_python_on_values_of_every_magnitude(decimals: int) -> None:
    rng = np.random.default_rng(100 + decimals)
    exponents = rng.uniform(-20, MAX_DIGITS - decimals - 1, 4000)
    values = rng.choice([-1.0, 1.0], 4000) * 10.0**exponents
    values[::97] = np.nan
    values[::89] = -0.0
    values[1::89] = np.inf
    values[2::89] = -np.inf
    values = values.reshape(-1, 8)
    blocks = [(values, decimals)]
    assert format_table(blocks, nan="NaN") == python_text(blocks, nan="NaN")


@pytest.mark.parametrize("decimals", [0, 1, 2, 3, 4, 6, 7, 9, 12])
def test_it_rounds_products_next_to_a_half_as_python_does(decimals: int) -> None:
    # the doubles nearest to k.5 / 10**d and their neighbours: the scaled product lies
    # within an ulp of the half, on either side or on it
    rng = np.random.default_rng(decimals)
    k = rng.integers(0, 10 ** min(MAX_DIGITS - decimals - 1, 9), 3000)
    halves = (k + 0.5) / 10.0**decimals
    values = np.concatenate([halves, np.nextafter(halves, 0), np.nextafter(halves, np.inf)])
    values *= rng.choice([-1.0, 1.0], values.size)
    blocks = [(values.reshape(-1, 3), decimals)]
    assert format_table(blocks) == python_text(blocks)


def test_it_writes_values_up_to_max_digits() -> None:
    assert format_table([(np.array([2.0**53 - 2]), 0)]) == b"9007199254740990\n"
    for d in range(MAX_DIGITS):
        top = (2.0**53 - 8) / 10.0**d  # scaled, within a few units of the largest it writes
        values = np.array([top, -top, np.nextafter(top, 0), (4.6e15 + 0.5) / 10.0**d])
        values = np.concatenate([values, 10.0 ** (MAX_DIGITS - d - 1) * np.array([1, 8.75])])
        blocks = [(values, d)]
        assert format_table(blocks) == python_text(blocks)
        with pytest.raises(ValueError, match="more than 16 digits"):
            format_table([(np.array([1.0, 2.0**53 / 10.0**d]), d)])
    with pytest.raises(ValueError, match="more than 16 digits"):
        format_table([(np.array([0.0]), 16)])
    with pytest.raises(ValueError, match="more than 16 digits"):
        format_table([(np.array([1e308]), 4)])  # the scaled value overflows


def test_it_rounds_ties_of_products_above_2_to_the_52_to_even() -> None:
    # 460000000000000.25 and .75: the product by 10 ties between two integers
    values = np.array([4.6e14 + 0.25, 4.6e14 + 0.75, 4.6e14 + 0.0625, -(4.6e14 + 0.8125)])
    assert format_table([(values, 1)]) == python_text([(values, 1)])


def test_it_writes_float32_and_integer_dtypes_as_their_exact_value() -> None:
    rng = np.random.default_rng(3)
    f32 = (rng.normal(0, 300, (500, 4)) * 10.0 ** rng.integers(-6, 4, (500, 4))).astype(np.float32)
    f32[::37, 1] = np.nan
    ints = [rng.integers(-(2**31), 2**31, 500).astype(t) for t in (np.int64, np.int32)]
    small = [rng.integers(0, 60000, 500).astype(t) for t in (np.uint16, np.uint64, np.int16)]
    flags = rng.random((500, 2)) < 0.5
    for d in (0, 3, 4, 6):
        blocks = [(f32, d), *((x, d) for x in ints + small), (flags, d)]
        want = python_text([(np.asarray(v, float), dd) for v, dd in blocks])
        assert format_table(blocks) == want
    big = np.array([2**53 - 2, -(2**53 - 2), 123456789012345], np.int64)
    assert format_table([(big, 0)]) == b"9007199254740990\n-9007199254740990\n123456789012345\n"


def test_it_reads_blocks_of_any_memory_layout() -> None:
    rng = np.random.default_rng(4)
    base = rng.normal(0, 100, (300, 12))
    base[rng.random(base.shape) < 0.05] = np.nan
    flags = rng.random((300, 12)) < 0.3
    layouts = [base, np.asfortranarray(base), base[::-1], base[:, ::-2], base.T.copy().T]
    layouts += [base.astype(">f8"), base[:, 3], np.asfortranarray(flags), flags[::-1, ::3]]
    blocks = [(m, d) for m, d in zip(layouts, [4, 3, 2, 4, 1, 6, 0, 0, 0], strict=True)]
    assert format_table(blocks, sep="\t") == python_text(blocks, sep="\t")


def test_it_yields_whole_rows_in_pieces_that_join_to_the_table() -> None:
    rng = np.random.default_rng(5)
    values = np.asfortranarray(rng.normal(0, 500, (20_000, 5)))
    blocks = [(np.arange(20_000), 0), (values, 4), (values[:, 0] < 0, 0)]
    pieces = [bytes(p) for p in iter_table(blocks, newline="\r\n")]
    assert len(pieces) > 1
    assert all(p.endswith(b"\r\n") for p in pieces)
    assert b"".join(pieces) == python_text(blocks, newline="\r\n")


def test_it_names_a_value_too_large_in_a_later_piece() -> None:
    values = np.zeros((20_000, 3))
    values[15_000, 2] = -3.5e12
    with pytest.raises(ValueError, match=r"-3500000000000\.0 with 4 decimals"):
        format_table([(np.arange(20_000), 0), (values, 4)])


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=20),
    st.integers(0, MAX_DIGITS - 1),
)
def test_it_writes_any_float_as_python_does_or_refuses_it(values: list[float], d: int) -> None:
    x = np.array(values)
    top = np.abs(x[np.isfinite(x)]).max(initial=0.0) * 2.0**-53 * 10.0**d  # 1: the limit
    if top > 1.001:
        with pytest.raises(ValueError, match="more than 16 digits"):
            format_table([(x, d)])
        return
    if top > 0.999:
        return  # whether it fits depends on the rounding: tested above
    got = format_table([(x, d)], nan="nan")
    assert got.decode().splitlines() == [cell(v, d, "nan") for v in values]
