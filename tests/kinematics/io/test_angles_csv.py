"""The angle table CSV: header, values, empty missing cells, fill flags."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from kinematics.io.angles_csv import write_angles_csv
from kinematics.pipeline import AngleTable


def test_it_writes_every_angle_then_its_fill_flag(tmp_path: Path) -> None:
    values = np.array([[10.25, -3.5], [np.nan, 0.125], [1e-7, -120.0]])
    filled = np.array([[False, True], [False, False], [True, True]])
    frames = np.array([695, 696, 697])
    table = AngleTable(
        frames, (frames - 695) / 120.0, ("mcp2_flexion", "mcp2_abduction"), values, filled
    )
    path = write_angles_csv(tmp_path / "grasp_angles.csv", table, decimals=4)
    rows = list(csv.reader(path.read_text().splitlines()))
    assert rows[0] == ["frame", "time", "mcp2_flexion", "mcp2_abduction", "mcp2_flexion_filled",
                       "mcp2_abduction_filled", "quality_flag"]  # fmt: skip
    assert rows[1] == ["695", "0.000000", "10.2500", "-3.5000", "0", "1", "0"]
    assert rows[2] == ["696", "0.008333", "", "0.1250", "0", "0", "0"]
    assert rows[3] == ["697", "0.016667", "0.0000", "-120.0000", "1", "1", "0"]


def test_it_writes_the_quality_flag_of_each_frame_after_the_fill_flags(tmp_path: Path) -> None:
    frames = np.array([1, 2, 3])
    table = AngleTable(
        frames,
        (frames - 1) / 100.0,
        ("pip3_flexion",),
        np.array([[1.0], [2.0], [3.0]]),
        np.zeros((3, 1), dtype=bool),
        flags=np.array([0, 6, 8], dtype=np.uint8),
    )
    rows = list(csv.reader(write_angles_csv(tmp_path / "q.csv", table).read_text().splitlines()))
    assert rows[0][-2:] == ["pip3_flexion_filled", "quality_flag"]
    assert [r[-1] for r in rows[1:]] == ["0", "6", "8"]


def test_it_writes_fill_flags_given_as_numbers_like_bools(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    values = rng.normal(0, 40, (300, 3))
    filled = rng.random((300, 3)) < 0.2
    frames = np.arange(1, 301)
    names = ("a", "b", "c")
    table = AngleTable(frames, (frames - 1) / 100.0, names, np.asfortranarray(values), filled)
    want = write_angles_csv(tmp_path / "x.csv", table).read_bytes()
    table = AngleTable(frames, (frames - 1) / 100.0, names, values, filled.astype(float))
    assert write_angles_csv(tmp_path / "y.csv", table).read_bytes() == want
    rows = list(csv.reader(want.decode().splitlines()))[1:]
    assert [r[5:8] for r in rows] == [["1" if f else "0" for f in row] for row in filled]
    assert [r[2:5] for r in rows] == [[f"{v:.4f}" for v in row] for row in values]
