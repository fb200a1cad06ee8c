"""OpenSim .mot: what we write loads in OpenSim (TimeSeriesTable and Storage)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinematics.errors import KinematicsInputError
from kinematics.io.mot import read_mot, write_mot

COLUMNS = [f"angle_{i}" for i in range(30)]


def motion(n: int = 240, *, gaps: bool = False) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(4)
    values = np.cumsum(rng.normal(0, 1.0, (n, len(COLUMNS))), axis=0)
    if gaps:
        values[10:14, 3] = np.nan
    return np.arange(n) / 120.0, values


def test_it_writes_the_opensim_header(tmp_path: Path) -> None:
    time, values = motion(3)
    text = write_mot(tmp_path / "grasp.mot", time, COLUMNS, values, name="grasp").read_text()
    lines = text.split("\n")
    assert lines[:6] == [
        "grasp",
        "version=1",
        "nRows=3",
        "nColumns=31",
        "inDegrees=yes",
        "endheader",
    ]
    assert lines[6] == "\t".join(["time", *COLUMNS])
    assert lines[7].startswith("0.000000\t")


def test_opensim_timeseriestable_loads_it_with_its_gaps(tmp_path: Path) -> None:
    opensim = pytest.importorskip("opensim")
    time, values = motion(gaps=True)
    path = write_mot(tmp_path / "task.mot", time, COLUMNS, values)
    table = opensim.TimeSeriesTable(str(path))
    assert (table.getNumRows(), table.getNumColumns()) == (240, 30)
    assert list(table.getColumnLabels()) == COLUMNS
    np.testing.assert_allclose(np.array(table.getIndependentColumn()), time, atol=5e-7)
    got = table.getMatrix().to_numpy()
    np.testing.assert_array_equal(np.isnan(got), np.isnan(values))
    np.testing.assert_allclose(got, values, rtol=0, atol=5e-5)


def test_opensim_storage_loads_it_in_degrees(tmp_path: Path) -> None:
    opensim = pytest.importorskip("opensim")
    time, values = motion()
    storage = opensim.Storage(str(write_mot(tmp_path / "task.mot", time, COLUMNS, values)))
    assert storage.getSize() == 240 and storage.isInDegrees()
    labels = storage.getColumnLabels()
    assert [labels.get(i) for i in range(labels.getSize())] == ["time", *COLUMNS]
    column = opensim.ArrayDouble()
    storage.getDataColumn("angle_7", column)
    got = np.array([column.get(i) for i in range(column.getSize())])
    np.testing.assert_allclose(got, values[:, 7], rtol=0, atol=5e-5)


def test_it_reads_back_what_it_writes(tmp_path: Path) -> None:
    time, values = motion(gaps=True)
    columns, back = read_mot(write_mot(tmp_path / "task.mot", time, COLUMNS, values, decimals=4))
    assert columns == ["time", *COLUMNS]
    np.testing.assert_allclose(back[:, 0], np.round(time, 6), atol=1e-12)
    np.testing.assert_allclose(back[:, 1:], np.round(values, 4), atol=1e-12)
    assert np.isnan(back[10:14, 4]).all()


def test_it_refuses_values_that_do_not_match_the_columns(tmp_path: Path) -> None:
    time, values = motion(5)
    with pytest.raises(KinematicsInputError, match=r"x.mot: values of shape \(5, 30\)"):
        write_mot(tmp_path / "x.mot", time, COLUMNS[:-1], values)


def test_read_mot_names_the_line_of_a_bad_row(tmp_path: Path) -> None:
    time, values = motion(5)
    path = write_mot(tmp_path / "x.mot", time, COLUMNS, values)
    lines = path.read_text().split("\n")
    lines[9] = lines[9].rsplit("\t", 1)[0]
    path.write_text("\n".join(lines))
    with pytest.raises(KinematicsInputError, match="x.mot, line 10: expected 31 cells, found 30"):
        read_mot(path)


def test_each_column_can_have_its_own_decimals(tmp_path: Path) -> None:
    values = np.array([[1.23456789, 2.5, -0.000012345]])
    path = write_mot(tmp_path / "m.mot", np.zeros(1), ["a", "b", "c"], values, decimals=[6, 2, 6])
    assert path.read_text().splitlines()[-1] == "0.000000\t1.234568\t2.50\t-0.000012"
    with pytest.raises(KinematicsInputError, match="2 decimals given for 3 columns"):
        write_mot(tmp_path / "m.mot", np.zeros(1), ["a", "b", "c"], values, decimals=[6, 2])
