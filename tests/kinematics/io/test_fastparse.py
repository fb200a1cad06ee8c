"""The vectorised parser gives what float() gives, and locates bad rows and cells."""

from __future__ import annotations

import multiprocessing
import os
import random
import re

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


NUMBER = re.compile(rb"\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*|\s*[+-]?(nan|inf)\s*", re.I)


def bits(values: np.ndarray) -> np.ndarray:
    return np.asarray(values, np.float64).view(np.int64)


def random_number(rng: random.Random) -> str:
    """A decimal number as writers may give it: any digits, point, exponent, sign."""
    digits = "".join(rng.choice("0123456789") for _ in range(rng.randint(1, 20)))
    if rng.random() < 0.3:
        digits = "0" * rng.randint(1, 4) + digits
    point = rng.randint(0, len(digits))
    text = digits[:point] + "." + digits[point:] if rng.random() < 0.8 else digits
    if rng.random() < 0.3:
        text += rng.choice("eE") + rng.choice(["", "+", "-"]) + str(rng.randint(0, 330))
    return rng.choice(["", "", "-", "+"]) + text


def test_it_gives_float_bit_for_bit_on_random_decimal_strings() -> None:
    rng = random.Random(7)
    for _ in range(20):
        cells = [random_number(rng) for _ in range(5000)]
        got = parse("\n".join(cells) + "\n", 1)[:, 0]
        np.testing.assert_array_equal(bits(got), bits([float(c) for c in cells]))


@pytest.mark.parametrize("n_digits", range(1, 18))
def test_it_gives_float_for_every_length_and_place_of_the_point(n_digits: int) -> None:
    rng = random.Random(n_digits)
    cells = []
    for point in range(n_digits + 1):
        for sign in ("", "-", "+"):
            digits = "".join(rng.choice("0123456789") for _ in range(n_digits))
            cells.append(sign + digits[:point] + "." + digits[point:])
            cells.append(sign + digits)
    text = ",".join(cells) + "\r\n"
    np.testing.assert_array_equal(bits(parse(text, len(cells))[0]), bits([float(c) for c in cells]))


EDGE = [
    "1.59028E-15", "1e22", "1e23", "1e-22", "1e-23", "123456789012345e-30", "0e999",
    "-0e-999", "1e400", "-1e400", "1e-400", "4.9e-324", "2.2250738585072014e-308",
    "1.7976931348623157e308", "9007199254740992", "9007199254740993", "0.1", "0.30000000000000004",
    "123456789012345678901234567890", "0.000000000000000000000000001234", "1E+05", "1e0005",
    "nan", "NaN", "-nan", "+inf", "-INF", " 7 ", "\t-1.5", "5.", ".5", "-.5", "+0", "-0",
]  # fmt: skip


def test_it_reads_exponents_and_edge_numbers_as_float_does() -> None:
    got = parse(",".join(EDGE) + "\n", len(EDGE))[0]
    np.testing.assert_array_equal(bits(got), bits([float(c) for c in EDGE]))


def test_it_accepts_what_the_number_pattern_accepts_and_nothing_else() -> None:
    rng = random.Random(3)
    for _ in range(3000):
        cell = "".join(rng.choice("0123456789.eE+- \tnaifNAIF") for _ in range(rng.randint(1, 7)))
        text = f"1,{cell},2\n"
        if NUMBER.fullmatch(cell.encode()):
            assert bits(parse(text, 3)[0, 1]) == bits(float(cell)), cell
        else:
            with pytest.raises(fastparse.CellError) as err:
                parse(text, 3)
            assert (err.value.row, err.value.column, err.value.text) == (0, 1, cell)


@pytest.mark.parametrize("bad", [" ", "infinity", "nana", "1e5e5", "1..2", "١", "1_000"])
def test_it_refuses_more_cells_that_are_not_numbers(bad: str) -> None:
    with pytest.raises(fastparse.CellError) as err:
        parse(f"1,2\r\n3,{bad}\r\n", 2)
    assert (err.value.row, err.value.column) == (1, 1)
    assert err.value.text == bad.encode().decode("latin-1")  # as the bytes are


def test_it_treats_the_cr_before_a_line_break_as_part_of_it() -> None:
    got = parse("1,2.5\r\n3,\r\n,4\r\n5,6\r", 2)
    np.testing.assert_array_equal(got, [[1, 2.5], [3, np.nan], [np.nan, 4], [5, 6]])
    np.testing.assert_array_equal(parse("1\r,2\n", 2), [[1, 2]])  # a CR inside is a space
    with pytest.raises(fastparse.CellError) as err:
        parse("1,2\r\n3,x\r\n", 2)
    assert err.value.text == "x"


def test_it_parses_a_last_row_without_line_break_and_tells_one_cut_short() -> None:
    np.testing.assert_array_equal(parse("1,2\r\n3,4", 2), [[1, 2], [3, 4]])
    np.testing.assert_array_equal(parse("-7.25", 1), [[-7.25]])
    with pytest.raises(fastparse.RowLengthError) as err:
        parse("1,2\r\n3,4\r\n5", 2)
    assert (err.value.row, err.value.found, err.value.cut) == (2, 1, True)
    with pytest.raises(fastparse.RowLengthError) as err:
        parse("1,2\r\n3,4\r\n5,6,7", 2)
    assert (err.value.row, err.value.found, err.value.cut) == (2, 3, True)


@pytest.mark.parametrize("chunk", [16, 1 << 22])
def test_it_names_the_first_bad_row_and_cell_whichever_piece_they_are_in(
    monkeypatch: pytest.MonkeyPatch, chunk: int
) -> None:
    monkeypatch.setattr(fastparse, "_CHUNK", chunk)
    rows = [f"{i},{i}.5,-{i}" for i in range(300)]
    with pytest.raises(fastparse.CellError) as cell_err:
        parse("\n".join(rows[:200] + ["1,z,3"] + rows[201:250] + ["1,y,3"] + rows[251:]), 3)
    assert (cell_err.value.row, cell_err.value.column, cell_err.value.text) == (200, 1, "z")
    # a row of another length wins over a cell that is not a number, wherever it is
    with pytest.raises(fastparse.RowLengthError) as row_err:
        parse("\n".join(rows[:5] + ["1,z,3"] + rows[6:280] + ["1,2,3,4,5"] + rows[281:]), 3)
    assert (row_err.value.row, row_err.value.found, row_err.value.cut) == (280, 5, False)


def test_it_hands_many_long_numbers_to_float() -> None:
    cells = [f"{i}.{i:017d}" for i in range(3000)]  # more than one piece reports at first
    got = parse("\n".join(cells) + "\n", 1)[:, 0]
    np.testing.assert_array_equal(bits(got), bits([float(c) for c in cells]))


def test_it_keeps_the_padded_buffer_and_finds_where_digit_lines_stop() -> None:
    text = fastparse.PaddedText.of(b"1,2\n")
    assert text.buf.tolist() == [49, 44, 50, 10] + [0] * fastparse.PAD
    rng = random.Random(5)
    end_of_data = re.compile(rb"\n(?![0-9])")
    for _ in range(500):
        data = bytes(rng.choice(b"0123456789,\r\nT") for _ in range(rng.randint(0, 200)))
        for pos in range(0, len(data) + 1, 5):
            match = end_of_data.search(data, pos)
            assert fastparse.digit_lines_end(data, pos) == (match.end() if match else len(data))


def parse_in_pieces(text: str) -> np.ndarray:
    return parse(text, 2)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_process_parses_with_threads_of_its_own(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fastparse, "_CHUNK", 64)
    text = "".join(f"{i},-{i}.25\r\n" for i in range(200))
    expected = parse(text, 2)  # the parent's threads exist now
    with multiprocessing.get_context("fork").Pool(1) as pool:
        got = pool.apply_async(parse_in_pieces, (text,)).get(timeout=120)
    np.testing.assert_array_equal(got, expected)


def test_parsing_leaves_no_reference_cycle_holding_the_text():
    # a cycle would keep every file's text and table until the cyclic collector ran, so a
    # reader going through many files would grow by a file each time
    import gc

    data = b"1.5\t2.25\n" * 10_000
    fastparse.parse_rows(fastparse.PaddedText.of(data), 0, len(data), 2, sep=b"\t")  # the pool
    gc.collect()
    gc.disable()
    try:
        fastparse.parse_rows(fastparse.PaddedText.of(data), 0, len(data), 2, sep=b"\t")
        assert gc.collect() == 0
    finally:
        gc.enable()


def test_more_cells_left_to_float_than_the_first_room_are_all_parsed():
    cells = ["1.59028E-15", "123456789012345e-30"] * 1500  # 3,000 cells the kernel leaves
    data = ("\n".join(cells) + "\n").encode()
    out = fastparse.parse_rows(fastparse.PaddedText.of(data), 0, len(data), 1)
    assert out[:, 0].tolist() == [float(c) for c in cells]


def test_a_writable_buffer_parses_as_its_bytes() -> None:
    data = b"1,2.5\n-3,\n4,5e-3\n"
    writable = bytearray(data)
    got = fastparse.parse_rows(fastparse.PaddedText.of(writable), 0, len(writable), 2)
    np.testing.assert_array_equal(got, parse(data.decode(), 2))
    assert fastparse.digit_lines_end(writable, 0) == fastparse.digit_lines_end(data, 0)
    assert bytes(writable) == data  # read in place, never written
