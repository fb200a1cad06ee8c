"""The vectorised parser gives what float() gives, and locates bad rows and cells."""

from __future__ import annotations

import random

import numpy as np
import pytest

from kinematics.io import fastparse


def parse(text: str, n_cols: int, sep: bytes = b",") -> np.ndarray:
    data = text.encode()
    return fastparse.parse_rows(fastparse.PaddedText.of(data), 0, len(data), n_cols, sep=sep)


def random_cell(rng: random.Random) -> str:
    kind = rng.random()
    if kind < 0.3:
        return f"{rng.uniform(-3000, 3000):g}"
    if kind < 0.45:
        return f"{rng.uniform(-1, 1) * 10 ** rng.randint(-30, 30):.{rng.randint(1, 12)}E}"
    if kind < 0.6:
        return str(rng.randint(-(10 ** rng.randint(1, 18)), 10 ** rng.randint(1, 18)))
    if kind < 0.85:
        digits = "".join(rng.choice("0123456789") for _ in range(rng.randint(1, 9)))
        cut = rng.randint(0, len(digits))
        return rng.choice(["", "-", "+"]) + digits[:cut] + "." + digits[cut:]
    if kind < 0.9:
        return rng.choice(["nan", "NaN", "-0", "-0.0", ".5", "5.", "-.5", "1e5", "1E+05", "2.5e-3"])
    if kind < 0.95:
        return ""
    return f"{rng.uniform(-1, 1):.{rng.randint(10, 20)}f}"  # longer than the fast routes


@pytest.mark.parametrize("chunk", [64, 4096, 1 << 19])
def test_it_parses_like_float_across_chunk_boundaries(
    monkeypatch: pytest.MonkeyPatch, chunk: int
) -> None:
    monkeypatch.setattr(fastparse, "_CHUNK", chunk)
    rng = random.Random(chunk)
    cells = [[random_cell(rng) for _ in range(7)] for _ in range(400)]
    text = "\r\n".join(",".join(row) for row in cells) + "\r\n"
    got = parse(text, 7)
    expected = np.array([[float(c) if c else np.nan for c in row] for row in cells])
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(expected))  # -0.0 stays -0.0


def test_it_parses_tab_separated_rows_and_a_last_row_without_line_break() -> None:
    np.testing.assert_array_equal(parse("1\t2.5\n3\t\n4\t-5", 2, sep=b"\t"),
                                  [[1, 2.5], [3, np.nan], [4, -5]])  # fmt: skip


@pytest.mark.parametrize(
    "bad", ["1.2.3", "-", ".", "1-2", "abc", "1e", "e5", "1e5.5", "--1", "0x10", "1 2"]
)
def test_it_refuses_cells_that_are_not_numbers(bad: str) -> None:
    with pytest.raises(fastparse.CellError) as err:
        parse(f"1,2,3\n4,{bad},6\n", 3)
    assert (err.value.row, err.value.column, err.value.text) == (1, 1, bad)


def test_it_reports_the_first_row_of_another_length() -> None:
    with pytest.raises(fastparse.RowLengthError) as err:
        parse("1,2,3\n4,5,6\n7,8\n9,1,2\n", 3)
    assert (err.value.row, err.value.found, err.value.expected, err.value.cut) == (2, 2, 3, False)


def test_it_tells_a_last_row_cut_short() -> None:
    with pytest.raises(fastparse.RowLengthError) as err:
        parse("1,2,3\n4,5", 3)
    assert (err.value.row, err.value.cut) == (1, True)
