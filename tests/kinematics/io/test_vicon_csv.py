"""Vicon Nexus CSV: the real exports, their variants, broken files, and the writer."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from kinematics.capture import Capture
from kinematics.errors import KinematicsInputError
from kinematics.io.vicon_csv import read_vicon_csv, write_vicon_csv

DATA = Path(__file__).resolve().parents[2] / "data" / "vicon_nexus_csv"
PYOMECA = DATA / "pyomeca_markers.csv"
PYCGM = DATA / "pyCGM_Movement_trial_ModelOutputs.csv"
LEGACY = DATA / "pyCGM_Sample_Static_legacyTRAJECTORIES.csv"


def marker(capture: Capture, label: str) -> np.ndarray:
    return next(ch.values for ch in capture.markers if ch.label == label)


def output(capture: Capture, label: str) -> np.ndarray:
    return next(ch.values for ch in capture.model_outputs if ch.label == label)


def all_markers(capture: Capture) -> np.ndarray:
    return np.stack([ch.values for ch in capture.markers])


@pytest.fixture(scope="module")
def pyomeca() -> Capture:
    return read_vicon_csv(PYOMECA)


@pytest.fixture(scope="module")
def pycgm() -> Capture:
    return read_vicon_csv(PYCGM)


def lines_of(path: Path) -> list[bytes]:
    """The file's lines, each with its own line break."""
    return path.read_bytes().splitlines(keepends=True)


def write(tmp_path: Path, name: str, lines: list[bytes]) -> Path:
    path = tmp_path / name
    path.write_bytes(b"".join(lines))
    return path


def message_of(path: Path) -> str:
    with pytest.raises(KinematicsInputError) as err:
        read_vicon_csv(path)
    message = str(err.value)
    assert "\n" not in message
    return message


# --- the real files -------------------------------------------------------------------


def test_it_reads_the_two_subjects_of_the_pyomeca_trajectories(pyomeca: Capture) -> None:
    assert pyomeca.format == "vicon-csv"
    assert pyomeca.rate_hz == 100.0
    assert pyomeca.units == "mm"
    assert pyomeca.subjects == ["boite", "Daphnee"]
    subjects = [ch.subject for ch in pyomeca.markers]
    assert (subjects.count("boite"), subjects.count("Daphnee")) == (8, 43)
    assert pyomeca.model_outputs == ()


def test_it_keeps_labels_and_splits_the_subject_off_at_the_first_colon(pyomeca: Capture) -> None:
    wrist = next(ch for ch in pyomeca.markers if ch.label == "Daphnee:WRIST")
    assert (wrist.name, wrist.subject, wrist.units) == ("WRIST", "Daphnee", "mm")
    assert [ch.name for ch in pyomeca.markers][-8:] == [
        "STYLr", "STYLr_up", "STYLu", "WRIST", "INDEX", "LASTC", "MEDH", "LATH"
    ]  # fmt: skip


def test_it_numbers_the_frames_as_the_file_does(pyomeca: Capture) -> None:
    np.testing.assert_array_equal(pyomeca.frames, np.arange(1, 581))


def test_it_reads_the_values_as_written(pyomeca: Capture) -> None:
    # first data row: 1,0,44.1628,-276.862,675.697,...
    np.testing.assert_array_equal(
        marker(pyomeca, "boite:gauche_ext")[0], [44.1628, -276.862, 675.697]
    )
    assert all_markers(pyomeca).shape == (51, 580, 3)


def test_it_leaves_empty_cells_missing(pyomeca: Capture) -> None:
    lastc = marker(pyomeca, "Daphnee:LASTC")
    frame = list(pyomeca.frames).index(119)
    assert np.isnan(lastc[frame]).all()
    assert not np.isnan(lastc[frame - 1]).any()
    assert np.isnan(all_markers(pyomeca)).sum() == 915  # the empty cells of the file


def test_it_reads_frames_starting_at_695(pycgm: Capture) -> None:
    np.testing.assert_array_equal(pycgm.frames, np.arange(695, 1018))
    assert pycgm.first_frame == 695 and pycgm.rate_hz == 120.0


def test_it_reads_model_outputs_without_trajectories(pycgm: Capture) -> None:
    assert pycgm.markers == ()
    assert pycgm.subjects == ["Test"]
    arm = {ch.label: ch for ch in pycgm.model_outputs if ch.label.startswith("Test:R")}
    for label in ("Test:RShoulderAngles", "Test:RElbowAngles", "Test:RWristAngles"):
        assert arm[label].units == "deg"
        assert arm[label].values.shape == (323, 3)
    assert arm["Test:RShoulderAngles"].name == "RShoulderAngles"
    hed = output(pycgm, "Test:HED")
    assert hed.shape == (323, 9)  # a segment output: RX..RZ, TX..TZ, SX..SZ


def test_it_reads_exponents(pycgm: Capture) -> None:
    # row of frame 695: ...,Test:LElbowAngles = 31.4244,1.59028E-15,6.1989E-12
    np.testing.assert_array_equal(
        output(pycgm, "Test:LElbowAngles")[0], [31.4244, 1.59028e-15, 6.1989e-12]
    )


def test_it_leaves_model_output_gaps_missing(pycgm: Capture) -> None:
    force = output(pycgm, "Test:LAnkleForce")  # empty cells in the first rows
    assert np.isnan(force[0]).all()
    assert (
        pycgm.model_outputs[
            [ch.label for ch in pycgm.model_outputs].index("Test:LAnkleForce")
        ].units
        == "N/kg"
    )


def test_it_reads_the_legacy_layout() -> None:
    capture = read_vicon_csv(LEGACY)
    assert capture.format == "vicon-csv-legacy"
    assert (capture.rate_hz, capture.units, capture.n_frames) == (100.0, "mm", 275)
    np.testing.assert_array_equal(capture.frames, np.arange(1, 276))
    assert capture.subjects == []
    labels = [ch.label for ch in capture.markers]
    assert labels[:3] == ["LFHD", "RFHD", "LBHD"] and "RFIN" in labels and "*111" in labels
    np.testing.assert_array_equal(marker(capture, "LFHD")[0], [174.5749207, 324.513031, 1728.94397])
    # Plug-in Gait angles written as pseudo-markers are model outputs
    outputs = {ch.label: ch for ch in capture.model_outputs}
    assert "LHipAngles" in outputs and "RShoulderAngles" not in labels
    assert outputs["RShoulderAngles"].units == "deg"
    assert len(outputs) == 26 and len(labels) == 141 - 26


# --- variants of real files that must read the same -------------------------------------


def test_it_reads_a_bom_and_crlf_variant_the_same(tmp_path: Path, pyomeca: Capture) -> None:
    path = write(tmp_path, "bom.csv", [b"\xef\xbb\xbf" + PYOMECA.read_bytes()])
    np.testing.assert_array_equal(all_markers(read_vicon_csv(path)), all_markers(pyomeca))


def test_it_reads_an_lf_variant_the_same(tmp_path: Path, pyomeca: Capture) -> None:
    path = write(tmp_path, "lf.csv", [PYOMECA.read_bytes().replace(b"\r\n", b"\n")])
    again = read_vicon_csv(path)
    np.testing.assert_array_equal(all_markers(again), all_markers(pyomeca))
    assert [ch.label for ch in again.markers] == [ch.label for ch in pyomeca.markers]


def test_it_reads_title_lines_with_or_without_comma_padding(
    tmp_path: Path, pyomeca: Capture
) -> None:
    lines = lines_of(PYOMECA)
    assert lines[0].startswith(b"Trajectories,,,")  # padded in the real file
    bare = [b"Trajectories\r\n", b"100\r\n", *lines[2:]]
    again = read_vicon_csv(write(tmp_path, "bare.csv", bare))
    np.testing.assert_array_equal(all_markers(again), all_markers(pyomeca))
    padded = lines_of(PYCGM)
    padded[1] = b"120" + b"," * 418 + b"\r\n"
    assert read_vicon_csv(write(tmp_path, "padded.csv", padded)).rate_hz == 120.0


def test_it_reads_blank_lines_before_a_section(tmp_path: Path, pyomeca: Capture) -> None:
    path = write(tmp_path, "blank.csv", [b"\r\n", b",,,\r\n", *lines_of(PYOMECA)])
    np.testing.assert_array_equal(all_markers(read_vicon_csv(path)), all_markers(pyomeca))


def test_it_converts_metres_to_millimetres(tmp_path: Path, pyomeca: Capture) -> None:
    lines = lines_of(PYOMECA)
    lines[4] = lines[4].replace(b"mm", b"m")
    capture = read_vicon_csv(write(tmp_path, "metres.csv", lines))
    assert capture.units == "m"
    np.testing.assert_allclose(all_markers(capture), all_markers(pyomeca) * 1000.0)


def test_it_skips_a_devices_section_and_aligns_model_outputs_by_frame(
    tmp_path: Path, pyomeca: Capture
) -> None:
    devices = [
        b"Devices,,,\r\n",
        b"2000,,,\r\n",
        b",,Imported Analog EMG - Voltage,\r\n",
        b"Frame,Sub Frame,1,2\r\n",
        b",,V,V\r\n",
        *[f"{f},{s},0.01,-2.61E-05\r\n".encode() for f in range(1, 4) for s in range(20)],
        b"\r\n",
    ]
    outputs = [
        b"Model Outputs\r\n",
        b"100\r\n",
        b",,Daphnee:RShoulderAngles,,,Daphnee:RElbowAngles,,\r\n",
        b"Frame,Sub Frame,X,Y,Z,X,Y,Z\r\n",
        b",,deg,deg,deg,deg,deg,deg\r\n",
        *[f"{f},0,{f}.5,-1,2,3,4,5\r\n".encode() for f in (3, 4, 10)],
        b"\r\n",
    ]
    path = write(tmp_path, "stack.csv", [*devices, *outputs, *lines_of(PYOMECA)])
    capture = read_vicon_csv(path)
    np.testing.assert_array_equal(all_markers(capture), all_markers(pyomeca))
    np.testing.assert_array_equal(capture.frames, pyomeca.frames)
    shoulder = output(capture, "Daphnee:RShoulderAngles")
    assert shoulder.shape == (580, 3)
    np.testing.assert_array_equal(shoulder[[2, 3, 9]], [[3.5, -1, 2], [4.5, -1, 2], [10.5, -1, 2]])
    assert np.isnan(np.delete(shoulder, [2, 3, 9], axis=0)).all()
    assert {ch.label: ch.units for ch in capture.model_outputs}["Daphnee:RElbowAngles"] == "deg"


def test_it_splits_subjects_with_spaces_and_digits_at_the_first_colon(tmp_path: Path) -> None:
    lines = [
        b"Trajectories\n100\n,,Subject 02:RFIN,,,Box 3:corner:a,,\n",
        b"Frame,Sub Frame,X,Y,Z,X,Y,Z\n,,mm,mm,mm,mm,mm,mm\n1,0,1,2,3,4,5,6\n",
    ]
    capture = read_vicon_csv(write(tmp_path, "names.csv", lines))
    assert [(ch.subject, ch.name) for ch in capture.markers] == [
        ("Subject 02", "RFIN"),
        ("Box 3", "corner:a"),
    ]


# --- broken files -----------------------------------------------------------------------


def test_it_names_the_line_of_a_file_cut_mid_row(tmp_path: Path) -> None:
    data = PYOMECA.read_bytes()
    lines = data.splitlines(keepends=True)
    cut = b"".join(lines[:299]) + lines[299][:40]  # line 300 cut after 40 bytes
    path = write(tmp_path, "cut.csv", [cut])
    message = message_of(path)
    assert "cut.csv" in message and "line 300" in message and "cut short" in message


def test_it_names_the_line_and_column_of_a_cell_that_is_not_a_number(tmp_path: Path) -> None:
    lines = lines_of(PYOMECA)
    cells = lines[99].split(b",")  # line 100, frame 95
    cells[3] = b"abc"  # the Y of the first marker
    lines[99] = b",".join(cells)
    message = message_of(write(tmp_path, "text.csv", lines))
    assert "text.csv" in message and "line 100" in message
    assert "'boite:gauche_ext' Y" in message and "'abc'" in message


def test_it_names_the_line_of_a_row_with_a_missing_cell(tmp_path: Path) -> None:
    lines = lines_of(PYOMECA)
    lines[200] = lines[200].replace(b",", b"", 1)
    message = message_of(write(tmp_path, "short.csv", lines))
    assert (
        "short.csv" in message
        and "line 201" in message
        and "expected 155 cells, found 154" in message
    )


def test_it_refuses_an_unknown_unit_naming_the_line_and_the_unit(tmp_path: Path) -> None:
    lines = lines_of(PYOMECA)
    lines[4] = lines[4].replace(b"mm", b"in", 3)
    message = message_of(write(tmp_path, "inches.csv", lines))
    assert "inches.csv" in message and "line 5" in message and "'in,in,in'" in message


def test_it_refuses_an_empty_file(tmp_path: Path) -> None:
    message = message_of(write(tmp_path, "empty.csv", []))
    assert "empty.csv" in message and "line 1" in message and "empty" in message


def test_it_refuses_binary_garbage(tmp_path: Path) -> None:
    garbage = np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes()
    message = message_of(write(tmp_path, "garbage.csv", [garbage]))
    assert "garbage.csv" in message and "line 1" in message and "binary" in message


def test_it_refuses_a_csv_that_is_not_a_vicon_export(tmp_path: Path) -> None:
    path = write(tmp_path, "table.csv", [b"a,b,c\n"] + [b"1,2,3\n"] * 40)
    message = message_of(path)
    assert "table.csv" in message and "line 1" in message and "'a,b,c'" in message


def test_it_refuses_a_file_with_only_a_devices_section(tmp_path: Path) -> None:
    lines = [b"Devices\r\n2000\r\n,,EMG,\r\nFrame,Sub Frame,1\r\n,,V\r\n1,0,0.5\r\n"]
    message = message_of(write(tmp_path, "analog.csv", lines))
    assert "analog.csv" in message and "line 1" in message and "found Devices" in message


def test_it_refuses_a_rate_that_is_not_a_number(tmp_path: Path) -> None:
    lines = lines_of(PYOMECA)
    lines[1] = b"fast,,,\r\n"
    message = message_of(write(tmp_path, "rate.csv", lines))
    assert "rate.csv" in message and "line 2" in message and "'fast'" in message


def test_it_uses_the_given_name_in_messages(tmp_path: Path) -> None:
    path = write(tmp_path, "tmp123.upload", [])
    with pytest.raises(KinematicsInputError, match="grasp.csv, line 1"):
        read_vicon_csv(path, name="grasp.csv")


# --- the writer -------------------------------------------------------------------------


@pytest.mark.parametrize("newline", ["\r\n", "\n"])
def test_it_reads_back_what_it_writes(tmp_path: Path, pyomeca: Capture, newline: str) -> None:
    rng = np.random.default_rng(1)
    angles = rng.normal(0, 60, (pyomeca.n_frames, 3))
    angles[5:9] = np.nan
    frames = pyomeca.frames + 694
    capture = dataclasses.replace(
        pyomeca,
        frames=frames,
        model_outputs=(dataclasses.replace(pyomeca.markers[0], label="Daphnee:RShoulderAngles",
                                           name="RShoulderAngles", subject="Daphnee", units="deg",
                                           values=angles),),
    )  # fmt: skip
    path = write_vicon_csv(tmp_path / "out.csv", capture, decimals=5, newline=newline)
    assert path.read_bytes().count(b"\r\n") == (
        path.read_bytes().count(b"\n") if newline == "\r\n" else 0
    )
    again = read_vicon_csv(path)
    assert again.format == "vicon-csv" and again.rate_hz == pyomeca.rate_hz
    np.testing.assert_array_equal(again.frames, frames)
    assert [ch.label for ch in again.markers] == [ch.label for ch in pyomeca.markers]
    assert again.subjects == ["boite", "Daphnee"]
    np.testing.assert_allclose(all_markers(again), all_markers(pyomeca), rtol=0, atol=5e-6)
    np.testing.assert_array_equal(np.isnan(all_markers(again)), np.isnan(all_markers(pyomeca)))
    back = again.model_outputs[0]
    assert (back.label, back.units) == ("Daphnee:RShoulderAngles", "deg")
    np.testing.assert_allclose(back.values, np.round(angles, 5), rtol=0, atol=1e-12)


def test_it_reads_data_rows_padded_with_commas(tmp_path: Path, pyomeca: Capture) -> None:
    lines = [
        ln.replace(b"\r\n", b",,,\r\n") if i >= 5 else ln for i, ln in enumerate(lines_of(PYOMECA))
    ]
    again = read_vicon_csv(write(tmp_path, "wide.csv", lines))
    np.testing.assert_array_equal(all_markers(again), all_markers(pyomeca))
