"""C3D files: the same trials as the CSV exports, units, model outputs, bad files."""

from __future__ import annotations

import re
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from c3d_crafting import PC_INT, with_point_units

from kinematics.capture import Capture
from kinematics.errors import KinematicsInputError
from kinematics.io._common import length_unit
from kinematics.io.c3d import read_c3d
from kinematics.io.vicon_csv import read_vicon_csv

DATA = Path(__file__).resolve().parents[2] / "data"
PYOMECA_C3D = DATA / "c3d" / "pyomeca_markers_analogs.c3d"
PYCGM_C3D = DATA / "c3d" / "pyCGM_Movement_trial.c3d"
KTK_C3D = DATA / "c3d" / "ktk_kinematics_tennis_serve.c3d"


def stack(channels: tuple) -> np.ndarray:  # type: ignore[type-arg]
    return np.stack([ch.values for ch in channels])


@pytest.fixture(scope="module")
def pycgm() -> Capture:
    return read_c3d(PYCGM_C3D)


def test_it_matches_the_csv_export_of_the_same_pyomeca_trial() -> None:
    c3d = read_c3d(PYOMECA_C3D)
    csv = read_vicon_csv(DATA / "vicon_nexus_csv" / "pyomeca_markers.csv")
    assert [ch.label for ch in c3d.markers] == [ch.label for ch in csv.markers]
    assert c3d.subjects == ["boite", "Daphnee"]  # SUBJECTS:USES_PREFIXES = 1
    np.testing.assert_array_equal(c3d.frames, csv.frames)
    assert (c3d.rate_hz, c3d.units, c3d.format) == (100.0, "mm", "c3d")
    a, b = stack(c3d.markers), stack(csv.markers)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))  # negative residuals are gaps
    assert np.nanmax(np.abs(a - b)) <= 0.005  # the CSV rounds to 6 significant digits


def test_it_numbers_frames_from_the_header_first_frame(pycgm: Capture) -> None:
    np.testing.assert_array_equal(pycgm.frames, np.arange(695, 1018))
    assert pycgm.rate_hz == 120.0


def test_it_keeps_model_outputs_out_of_the_markers(pycgm: Capture) -> None:
    labels = {ch.label for ch in pycgm.markers}
    assert {"RSHO", "RUPA", "RELB", "RFRM", "RWRA", "RWRB", "RFIN", "*115"} <= labels
    outputs = {ch.label: ch for ch in pycgm.model_outputs}
    assert not labels & set(outputs)
    for group in ("FORCES", "MOMENTS", "POWERS"):  # left out altogether
        listed = ezc3d.c3d(str(PYCGM_C3D))["parameters"]["POINT"][group]["value"]
        assert not set(listed) & (labels | set(outputs))
    assert outputs["RShoulderAngles"].units == "deg"
    assert outputs["CentreOfMass"].units == "mm"
    assert pycgm.subjects == []  # USES_PREFIXES = 0: labels without prefix


def test_its_angles_match_the_model_outputs_csv_of_the_same_trial(pycgm: Capture) -> None:
    csv = read_vicon_csv(DATA / "vicon_nexus_csv" / "pyCGM_Movement_trial_ModelOutputs.csv")
    csv_outputs = {ch.name: ch.values for ch in csv.model_outputs}  # "Test:RShoulderAngles"
    np.testing.assert_array_equal(pycgm.frames, csv.frames)
    compared = 0
    for ch in pycgm.model_outputs:
        if ch.units != "deg":
            continue
        # within 5e-4 deg (the CSV's 6 significant digits) plus the C3D's float32 rounding
        np.testing.assert_allclose(ch.values, csv_outputs[ch.name], rtol=1e-6, atol=5e-4)
        compared += 1
    assert compared == 26


def test_it_converts_metres_to_millimetres() -> None:
    capture = read_c3d(KTK_C3D)
    raw = ezc3d.c3d(str(KTK_C3D))["data"]["points"]
    assert capture.units == "m" and capture.rate_hz == 50.0 and capture.n_frames == 1092
    assert len(capture.markers) == 39 and capture.subjects == ["Derrick"]
    rwra = [i for i, ch in enumerate(capture.markers) if ch.label == "Derrick:RWRA"][0]
    np.testing.assert_allclose(capture.markers[rwra].values, raw[:3, rwra].T * 1000.0)


def test_it_refuses_a_file_that_is_not_a_c3d(tmp_path: Path) -> None:
    path = tmp_path / "fake.c3d"
    path.write_bytes(b"Trajectories\r\n100\r\n" * 100)
    with pytest.raises(KinematicsInputError, match="fake.c3d: expected a C3D file"):
        read_c3d(path)


def test_it_refuses_a_cut_c3d_with_the_given_name(tmp_path: Path) -> None:
    path = tmp_path / "upload.bin"
    path.write_bytes(PYOMECA_C3D.read_bytes()[:6000])
    with pytest.raises(
        KinematicsInputError,
        match="trial.c3d: not a readable C3D file: the file ends inside its parameter section",
    ):
        read_c3d(path, name="trial.c3d")


@pytest.mark.parametrize(
    ("units", "factor"),
    [(b"mm  ", 1.0), (b"MM  ", 1.0), (b" mm\0", 1.0), (b"mete", 1000.0), (b"M   ", 1000.0)]
    + [(b"m\0\0\0", 1000.0), (b"cm  ", 10.0), (b"CM  ", 10.0)],
)
def test_it_reads_every_spelling_of_point_units_seen_in_real_files(
    tmp_path: Path, units: bytes, factor: float
) -> None:
    reference = read_c3d(PC_INT)
    capture = read_c3d(with_point_units(tmp_path / "u.c3d", units))
    np.testing.assert_array_equal(
        stack(capture.markers), stack(reference.markers) * factor
    )  # the sample's own units are mm
    assert capture.units == {1.0: "mm", 10.0: "cm", 1000.0: "m"}[factor]


@pytest.mark.parametrize("units", [b"in  ", b"feet", b"    ", b"mmm "])
def test_it_refuses_point_units_that_are_not_a_length_with_the_value_found(
    tmp_path: Path, units: bytes
) -> None:
    path = with_point_units(tmp_path / "u.c3d", units)
    found = repr(units.decode().strip() or units.decode())
    if not units.strip():
        read_c3d(path)  # blank units are as good as none: millimetres
        return
    with pytest.raises(KinematicsInputError, match="u.c3d: POINT:UNITS must be a length"):
        read_c3d(path)
    with pytest.raises(KinematicsInputError, match=re.escape(f"found {found}")):
        read_c3d(path)


@pytest.mark.parametrize(
    "text", ["mm", "millimeters", "cm", "m", "mete", "meters", "Metres", " M ", "mm\0\0"]
)
def test_length_spellings_map_to_mm_cm_or_m(text: str) -> None:
    assert length_unit(text) in ("mm", "cm", "m")
    assert length_unit(text + "x") is None


def test_it_refuses_a_c3d_cut_in_half_saying_how_many_frames_it_holds(tmp_path: Path) -> None:
    raw = PC_INT.read_bytes()  # 89 frames of 36 points and 16 x 4 analog samples, integers
    path = tmp_path / "half.c3d"
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(
        KinematicsInputError,
        match=r"half\.c3d: not a readable C3D file: the header declares 89 frames .* "
        r"\(about 37 frames\): it was cut short",
    ):
        read_c3d(path)
