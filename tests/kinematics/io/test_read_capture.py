"""read_capture picks the reader by extension, then by content."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from kinematics.errors import KinematicsInputError
from kinematics.io import read_capture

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
