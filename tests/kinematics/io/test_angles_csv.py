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
                       "mcp2_abduction_filled"]  # fmt: skip
    assert rows[1] == ["695", "0.000000", "10.2500", "-3.5000", "0", "1"]
    assert rows[2] == ["696", "0.008333", "", "0.1250", "0", "0"]
    assert rows[3] == ["697", "0.016667", "0.0000", "-120.0000", "1", "1"]
