"""read_capture picks the reader by extension, then by content."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from kinematics.errors import KinematicsInputError
from kinematics.io import read_capture, write_trc

DATA = Path(__file__).resolve().parents[2] / "data"


def test_it_reads_each_format_by_its_extension() -> None:
    assert read_capture(DATA / "vicon_nexus_csv" / "pyomeca_markers.csv").format == "vicon-csv"
    assert read_capture(DATA / "c3d" / "pyomeca_markers_analogs.c3d").format == "c3d"


def test_it_recognises_files_by_content_when_the_extension_says_nothing(tmp_path: Path) -> None:
    for src, fmt in (
        (DATA / "vicon_nexus_csv" / "pyomeca_markers.csv", "vicon-csv"),
        (DATA / "c3d" / "pyomeca_markers_analogs.c3d", "c3d"),
        (
            DATA / "vicon_nexus_csv" / "pyCGM_Sample_Static_legacyTRAJECTORIES.csv",
            "vicon-csv-legacy",
        ),
    ):
        upload = tmp_path / f"{fmt}.upload"
        shutil.copy(src, upload)
        assert read_capture(upload).format == fmt


def test_it_takes_the_extension_and_the_messages_from_the_given_name(tmp_path: Path) -> None:
    upload = tmp_path / "tmpabc"
    upload.write_bytes(b"")
    with pytest.raises(KinematicsInputError, match="^grasp.csv, line 1: the file is empty$"):
        read_capture(upload, name="grasp.csv")


def test_it_refuses_other_formats(tmp_path: Path) -> None:
    path = tmp_path / "notes.txt"
    path.write_text("hello\n")
    with pytest.raises(KinematicsInputError, match="notes.txt: expected a Vicon Nexus CSV"):
        read_capture(path)


def test_it_names_a_missing_file() -> None:
    with pytest.raises(KinematicsInputError, match="nowhere.csv: cannot read the file"):
        read_capture("nowhere.csv")


def _same_capture(a, b) -> None:
    assert (a.source, a.format, a.rate_hz, a.units) == (b.source, b.format, b.rate_hz, b.units)
    assert np.array_equal(a.frames, b.frames)
    for got, want in ((a.markers, b.markers), (a.model_outputs, b.model_outputs)):
        assert [c.label for c in got] == [c.label for c in want]
        for c, d in zip(got, want, strict=True):
            assert np.array_equal(c.values, d.values, equal_nan=True), c.label


def test_bytes_read_already_give_the_capture_of_the_file(tmp_path: Path) -> None:
    upload = tmp_path / "tmpxyz"  # no extension: the format comes from the bytes on disk
    shutil.copy(DATA / "vicon_nexus_csv" / "pyomeca_markers.csv", upload)
    markers = {"A": np.arange(12.0).reshape(4, 3), "B": np.full((4, 3), np.nan)}
    trc = write_trc(tmp_path / "task.trc", np.arange(1, 5), 100.0, markers)
    for path, name in (
        (DATA / "vicon_nexus_csv" / "pyomeca_markers.csv", None),
        (trc, None),
        (DATA / "vicon_nexus_csv" / "pyCGM_Sample_Static_legacyTRAJECTORIES.csv", None),
        (upload, "grasp.csv"),
        (DATA / "c3d" / "pyomeca_markers_analogs.c3d", None),  # read from its path
    ):
        from_bytes = read_capture(path, name=name, data=Path(path).read_bytes())
        _same_capture(from_bytes, read_capture(path, name=name))


def test_bytes_read_already_are_checked_as_the_file_would_be(tmp_path: Path) -> None:
    path = tmp_path / "grasp.csv"
    path.write_bytes(b"")
    with pytest.raises(KinematicsInputError, match="^grasp.csv, line 1: the file is empty$"):
        read_capture(path, data=b"")
