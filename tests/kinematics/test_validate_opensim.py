"""The process outputs in OpenSim 4.6: placed in the lab, IK-ready, and validate-opensim."""

from __future__ import annotations

import io
import sys
import zipfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from kinematics import cli, pipeline
from kinematics.angles import MOT_HAND_COLUMNS
from kinematics.errors import KinematicsInputError
from kinematics.io.trc import read_trc, write_trc
from kinematics.osim_validate import MISSING_MESSAGE, load_model, play
from kinematics.osim_validate import read_mot as opensim_read_mot
from kinematics.osim_validate import read_trc as opensim_read_trc
from kinematics.simulate import simulate_session
from kinematics.validate_opensim import validate

osim = pytest.importorskip("opensim")

SESSIONS = [("right", False), ("right", True), ("left", False), ("left", True)]
IK_FRAMES_S = 0.1  # 10 frames: OpenSim's IK takes a fraction of a second per frame


@pytest.fixture(autouse=True, scope="module")
def quiet_opensim():
    osim.Logger.removeFileSink()
    level = osim.Logger.getLevelString()
    osim.Logger.setLevelString("Warn")
    yield
    osim.Logger.setLevelString(level)


@cache
def processed(hand: str, omit_cmc34: bool, noise_mm: float = 0.0, duration_s: float = 1.0):
    sim = simulate_session(
        seed=2, hand=hand, omit_cmc34=omit_cmc34, noise_mm=noise_mm, axial=False,
        duration_s=duration_s,
    )  # fmt: skip
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], pipeline.ProcessOptions())
    return sim, result


def outputs(tmp_path: Path, hand: str, omit_cmc34: bool, **kw) -> Path:
    folder = tmp_path / f"out_{hand}_{int(omit_cmc34)}"
    pipeline.write_outputs(processed(hand, omit_cmc34, **kw)[1], folder)
    return folder


def lab_distances(folder: Path) -> dict[str, np.ndarray]:
    """Model markers played by OpenSim with our .mot against the .trc, in the lab, mm."""
    model = load_model(folder / "model.osim")
    columns, values, degrees = opensim_read_mot(folder / "grasp.mot")
    played = play(model, columns, values, in_degrees=degrees)
    measured = opensim_read_trc(folder / "grasp.trc")
    assert set(played) == set(measured)
    return {k: np.linalg.norm(played[k] - measured[k], axis=1) for k in played}


# --- placement in the lab ----------------------------------------------------------------


@pytest.mark.parametrize(("hand", "omit_cmc34"), SESSIONS)
def test_every_model_marker_lies_on_its_trc_marker_in_the_lab(tmp_path, hand, omit_cmc34):
    sim, _ = processed(hand, omit_cmc34)
    folder = outputs(tmp_path, hand, omit_cmc34)
    distances = lab_distances(folder)
    assert len(distances) == (27 if omit_cmc34 else 29)  # 4 forearm markers and the hand
    assert max(d.max() for d in distances.values()) < 0.5
    # The hand moved and turned in the lab meanwhile.
    wrist = sim.segment_frames["task"]["wrist"]
    assert np.linalg.norm(wrist[-1, :3, 3] - wrist[0, :3, 3]) > 200.0
    turn = np.degrees(np.arccos((np.trace(wrist[0, :3, :3].T @ wrist[-1, :3, :3]) - 1) / 2))
    assert turn > 30.0


def test_the_mot_carries_the_thorax_placement_first(tmp_path):
    folder = outputs(tmp_path, "right", False)
    columns, values, _ = opensim_read_mot(folder / "grasp.mot")
    assert columns[:6] == (
        "thorax_rx",
        "thorax_rz",
        "thorax_ry",
        "thorax_tx",
        "thorax_ty",
        "thorax_tz",
    )
    assert columns[-len(MOT_HAND_COLUMNS) :] == MOT_HAND_COLUMNS
    # Continuous angles (unwrapped), translations in metres within a lab.
    assert np.abs(np.diff(values[:, :3], axis=0)).max() < 30.0  # no 360-degree jumps
    assert np.abs(values[:, 3:6]).max() < 5.0


def test_without_the_placement_the_markers_are_far_from_the_lab_markers(tmp_path):
    """Guards the test above: a thorax left at the origin does not fit."""
    folder = outputs(tmp_path, "right", False)
    model = load_model(folder / "model.osim")
    columns, values, _ = opensim_read_mot(folder / "grasp.mot")
    played = play(model, columns[6:], values[:, 6:])
    measured = opensim_read_trc(folder / "grasp.trc")
    assert min(np.linalg.norm(played[k] - measured[k], axis=1).min() for k in played) > 100.0


# --- OpenSim's inverse kinematics with the shipped setup -----------------------------------


def ik_report(folder: Path, **kw) -> tuple[int, str]:
    out = io.StringIO()
    status = validate(folder, ik=True, out=out, **kw)
    return status, out.getvalue()


def coordinate_rms(text: str) -> dict[str, float]:
    rows = {}
    for line in text.splitlines():
        cells = line.split()
        if len(cells) == 3 and cells[0] in MOT_HAND_COLUMNS:
            rows[cells[0]] = float(cells[1])
    return rows


@pytest.mark.parametrize(("hand", "omit_cmc34"), SESSIONS)
def test_opensim_ik_with_the_shipped_setup_reproduces_our_hand_angles(tmp_path, hand, omit_cmc34):
    folder = outputs(tmp_path, hand, omit_cmc34, duration_s=IK_FRAMES_S)
    status, text = ik_report(folder)
    assert status == 0, text
    rms = coordinate_rms(text)
    assert set(rms) == set(MOT_HAND_COLUMNS)
    assert max(rms.values()) < 0.5, text
    assert "OpenSim IK, 10 frames: marker errors RMS 0.00" in text


@pytest.mark.parametrize("noise_mm", [0.5, 1.0])
def test_opensim_ik_on_noisy_markers_reports_how_far_the_two_methods_part(tmp_path, noise_mm):
    folder = outputs(tmp_path, "right", False, noise_mm=noise_mm, duration_s=IK_FRAMES_S)
    status, text = ik_report(folder)
    rms = coordinate_rms(text)
    print(f"noise {noise_mm} mm: largest IK RMS difference {max(rms.values()):.3f} deg")
    assert status == 0, text  # good data does not fail at the default thresholds
    assert set(rms) == set(MOT_HAND_COLUMNS)
    assert max(rms.values()) > 0.05  # noise parts the two methods measurably
    marker = next(s for s in text.splitlines() if "OpenSim IK" in s)
    assert float(marker.split("marker errors RMS ")[1].split()[0]) > 0.1 * noise_mm


def test_the_ik_setup_holds_the_arm_and_fits_the_rest(tmp_path):
    folder = outputs(tmp_path, "right", True, duration_s=IK_FRAMES_S)
    text = (folder / "grasp_ik_setup.xml").read_text()
    tool = osim.InverseKinematicsTool(str(folder / "grasp_ik_setup.xml"))
    tasks = tool.getIKTaskSet()
    names = {tasks.get(i).getName() for i in range(tasks.getSize())}
    markers = {c.name for c in read_trc(folder / "grasp.trc").markers}
    kept = {"shoulder_plane", "shoulder_elevation", "shoulder_rotation", "elbow_flexion", "pro_sup"}
    assert names == markers | kept
    assert "RCMC3" not in names and "CMC3" not in names  # interpolated: not a marker task
    assert "<time_range>0.000000 0.090000</time_range>" in text
    assert "<model_file>model.osim</model_file>" in text


# --- the command ---------------------------------------------------------------------------


def test_validate_opensim_fails_past_the_threshold_and_says_what_the_figure_means(tmp_path):
    folder = outputs(tmp_path, "right", False)
    trc = read_trc(folder / "grasp.trc")
    markers = {c.name: c.values for c in trc.markers}
    markers["FT2"] = markers["FT2"] + [0.0, 0.0, 9.0]  # 9 mm on one of 29 markers
    write_trc(folder / "grasp.trc", trc.frames, trc.rate_hz, markers)
    out = io.StringIO()
    assert validate(folder, max_rms_mm=1.0, out=out) == 1
    assert (
        "worst 9.00" in out.getvalue()
        and "mm (FT2" in out.getvalue()
        and "FAIL, above 1 mm" in out.getvalue()
    )
    out = io.StringIO()
    assert validate(folder, out=out) == 0  # RMS 1.67 mm: under the default
    assert "Good captures give about" in out.getvalue()


def test_validate_opensim_rejects_a_column_that_is_no_coordinate(tmp_path):
    folder = outputs(tmp_path, "left", True)
    mot = folder / "grasp.mot"
    mot.write_text(mot.read_text().replace("mcp2_flexion", "mcp2_flex"), encoding="utf-8")
    out = io.StringIO()
    assert validate(folder, out=out) == 1
    assert "mcp2_flex are not coordinates" in out.getvalue()


def test_validate_opensim_reads_a_bundle_folder_its_parent_and_its_zip(tmp_path, capsys):
    flat = outputs(tmp_path, "right", False)
    bundle = tmp_path / "unzipped" / "SIM01_2026-01-01_abcd1234"
    for sub in ("motions", "markers"):
        (bundle / sub).mkdir(parents=True)
    (bundle / "model.osim").write_bytes((flat / "model.osim").read_bytes())
    (bundle / "motions" / "grasp.mot").write_bytes((flat / "grasp.mot").read_bytes())
    (bundle / "markers" / "grasp.trc").write_bytes((flat / "grasp.trc").read_bytes())
    archive = tmp_path / "bundle.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for p in bundle.rglob("*"):
            z.write(p, p.relative_to(bundle.parent))
    for path in (bundle, bundle.parent, archive):
        assert cli.main(["validate-opensim", str(path)]) == 0
        text = capsys.readouterr().out
        assert "grasp: 100 frames, 29 markers, in the lab: RMS 0.00" in text, text


def test_validate_opensim_says_what_it_expected(tmp_path, capsys):
    assert cli.main(["validate-opensim", str(tmp_path)]) == cli.EXIT_BAD_INPUT
    assert "no model.osim; expected a process output folder" in capsys.readouterr().err
    (tmp_path / "notes.zip").write_text("not a zip")
    assert cli.main(["validate-opensim", str(tmp_path / "notes.zip")]) == cli.EXIT_BAD_INPUT
    assert "expected a folder or a bundle's .zip" in capsys.readouterr().err


def test_validate_opensim_ik_fails_a_task_without_a_setup_file(tmp_path):
    folder = outputs(tmp_path, "right", False)
    (folder / "grasp_ik_setup.xml").unlink()
    status, text = ik_report(folder)
    assert status == 1 and "no grasp_ik_setup.xml" in text


def test_validate_opensim_says_how_to_install_opensim(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "opensim", None)
    with pytest.raises(KinematicsInputError, match=r"pip install 'ujihand\[opensim\]'") as exc:
        validate(tmp_path)
    assert str(exc.value) == MISSING_MESSAGE
