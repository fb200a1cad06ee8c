"""OpenSim TRC: what we write loads in OpenSim and reads back; bad TRC files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinematics.errors import KinematicsInputError
from kinematics.io.c3d import read_c3d
from kinematics.io.trc import read_trc, write_trc

DATA = Path(__file__).resolve().parents[2] / "data"


@pytest.fixture(scope="module")
def markers() -> tuple[np.ndarray, float, dict[str, np.ndarray]]:
    capture = read_c3d(DATA / "c3d" / "pyCGM_Movement_trial.c3d")
    gappy = [ch for ch in capture.markers if np.isnan(ch.values).any()][:3]
    chosen = {ch.name: ch.values for ch in [*capture.markers[:30], *gappy]}
    return capture.frames, capture.rate_hz, chosen


def test_opensim_loads_the_trc_with_its_labels_values_and_gaps(tmp_path: Path, markers) -> None:  # type: ignore[no-untyped-def]
    opensim = pytest.importorskip("opensim")
    frames, rate, chosen = markers
    path = write_trc(tmp_path / "task.trc", frames, rate, chosen)
    table = opensim.TimeSeriesTableVec3(str(path))
    assert (table.getNumRows(), table.getNumColumns()) == (323, 33)
    assert list(table.getColumnLabels()) == list(chosen)
    assert table.getTableMetaDataAsString("Units") == "mm"
    times = np.array(table.getIndependentColumn())
    np.testing.assert_allclose(times, (frames - 695) / 120.0, atol=1e-6)
    gappy = [k for k, v in chosen.items() if np.isnan(v).any()]
    assert len(gappy) == 3
    for label in ("RFIN", "LBHD", *gappy):
        column = table.getDependentColumn(label)
        got = np.array([[column[i][j] for j in range(3)] for i in range(column.size())])
        np.testing.assert_allclose(got, chosen[label], atol=5.0001e-5)
        np.testing.assert_array_equal(np.isnan(got), np.isnan(chosen[label]))


def test_it_reads_back_what_it_writes(tmp_path: Path, markers) -> None:  # type: ignore[no-untyped-def]
    frames, rate, chosen = markers
    capture = read_trc(write_trc(tmp_path / "task.trc", frames, rate, chosen, decimals=4))
    assert (capture.format, capture.units, capture.rate_hz) == ("trc", "mm", 120.0)
    np.testing.assert_array_equal(capture.frames, frames)
    assert [ch.label for ch in capture.markers] == list(chosen)
    for ch in capture.markers:
        np.testing.assert_allclose(ch.values, chosen[ch.label], rtol=0, atol=5.0001e-5)


def test_opensim_loads_a_row_whose_last_marker_is_missing(tmp_path: Path) -> None:
    opensim = pytest.importorskip("opensim")
    xyz = np.array([[1.0, 2.0, 3.0], [np.nan, np.nan, np.nan]])
    path = write_trc(tmp_path / "t.trc", np.array([1, 2]), 100.0, {"A": xyz[::-1], "B": xyz})
    table = opensim.TimeSeriesTableVec3(str(path))
    b = table.getDependentColumn("B")
    assert table.getNumRows() == 2 and b[0][2] == 3.0 and np.isnan(b[1][0])


def test_it_converts_metres_on_reading(tmp_path: Path) -> None:
    xyz = np.array([[1.0, 2.0, 3.0], [0.5, np.nan, 0.25]])
    path = write_trc(tmp_path / "m.trc", np.array([10, 11]), 50.0, {"S:A": xyz}, units="m")
    capture = read_trc(path)
    assert capture.units == "m" and capture.markers[0].subject == "S"
    np.testing.assert_array_equal(capture.markers[0].values, xyz * 1000.0)
    np.testing.assert_array_equal(capture.frames, [10, 11])


def test_it_writes_the_header_opensim_expects(tmp_path: Path) -> None:
    xyz = np.zeros((2, 3))
    text = write_trc(tmp_path / "h.trc", np.array([5, 6]), 100.0, {"A": xyz, "B": xyz}).read_text()
    lines = text.split("\n")
    assert lines[0] == "PathFileType\t4\t(X/Y/Z)\th.trc"
    assert lines[2] == "100\t100\t2\t2\tmm\t100\t5\t2"
    assert lines[3] == "Frame#\tTime\tA\t\t\tB"
    assert lines[4] == "\t\tX1\tY1\tZ1\tX2\tY2\tZ2"
    assert lines[6] == "5\t0.000000\t0.0000\t0.0000\t0.0000\t0.0000\t0.0000\t0.0000\t"


def test_it_writes_markers_of_any_dtype_and_memory_layout_alike(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    xyz = rng.normal(0, 500, (40, 3))
    xyz[7] = np.nan
    frames = np.arange(10, 50)
    want = write_trc(tmp_path / "a.trc", frames, 100.0, {"A": xyz, "B": xyz[::-1] / 1000.0})
    text = want.read_bytes()
    rows = text.decode().split("\n")[6:-1]
    assert len(rows) == 40 and all(r.count("\t") == 8 and r.endswith("\t") for r in rows)
    assert rows[7].startswith("17\t0.070000\t\t\t\t")
    same = {"A": np.asfortranarray(xyz), "B": (xyz[::-1] / 1000.0).tolist()}
    got = write_trc(tmp_path / "b.trc", frames.astype(np.int32), 100.0, same)
    assert got.read_bytes() == text.replace(b"a.trc", b"b.trc")
    small = xyz.astype(np.float32)
    got = write_trc(tmp_path / "a.trc", frames, 100.0, {"A": small, "B": xyz[::-1] / 1000.0})
    rows32 = got.read_text().split("\n")[6:-1]
    assert rows32[0].split("\t")[2:5] == [f"{v:.4f}" for v in small[0].astype(float)]


def broken(tmp_path: Path, edit) -> str:  # type: ignore[no-untyped-def]
    xyz = np.arange(9.0).reshape(3, 3)
    path = write_trc(tmp_path / "b.trc", np.array([1, 2, 3]), 100.0, {"A": xyz})
    lines = path.read_text().split("\n")
    edit(lines)
    path.write_text("\n".join(lines))
    with pytest.raises(KinematicsInputError) as err:
        read_trc(path)
    return str(err.value)


def test_it_names_the_line_of_a_bad_cell(tmp_path: Path) -> None:
    def edit(lines: list[str]) -> None:
        lines[7] = lines[7].replace("4.0000", "four")

    message = broken(tmp_path, edit)
    assert message.startswith("b.trc, line 8:") and "'A' Y" in message and "'four'" in message


def test_it_refuses_other_units(tmp_path: Path) -> None:
    def edit(lines: list[str]) -> None:
        lines[2] = lines[2].replace("mm", "in")

    assert broken(tmp_path, edit) == "b.trc, line 3: expected Units mm or m, found 'in'"


def test_it_refuses_a_file_that_is_not_a_trc(tmp_path: Path) -> None:
    path = tmp_path / "x.trc"
    path.write_text("hello\n")
    with pytest.raises(KinematicsInputError, match="x.trc, line 1: expected a TRC file"):
        read_trc(path)


def test_it_reads_a_trc_written_by_opensim(tmp_path: Path) -> None:
    opensim = pytest.importorskip("opensim")
    table = opensim.TimeSeriesTableVec3()
    table.setColumnLabels(["RFIN", "RWRA"])
    for i in range(4):
        gap = opensim.Vec3(float("nan"), float("nan"), float("nan"))
        row = [opensim.Vec3(i, 2.5, -3.0), gap if i == 2 else opensim.Vec3(4.0, 5.0, i)]
        table.appendRow(i / 100.0, opensim.RowVectorVec3(row))
    table.addTableMetaDataString("DataRate", "100")
    table.addTableMetaDataString("Units", "mm")
    opensim.TRCFileAdapter.write(table, str(tmp_path / "os.trc"))
    capture = read_trc(tmp_path / "os.trc")
    assert [ch.label for ch in capture.markers] == ["RFIN", "RWRA"] and capture.rate_hz == 100.0
    np.testing.assert_array_equal(capture.markers[0].values[:, 0], [0, 1, 2, 3])
    assert np.isnan(capture.markers[1].values[2]).all()
    np.testing.assert_array_equal(capture.markers[1].values[3], [4.0, 5.0, 3.0])
