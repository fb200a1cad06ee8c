"""The generated OpenSim model, checked by OpenSim 4.6 itself, and validate-opensim."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from functools import cache
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

from kinematics import angles, pipeline
from kinematics.hand import JOINTS
from kinematics.io.osim import MARKER_BODIES, write_osim
from kinematics.io.osim_model import PLACEMENT_COORDINATES
from kinematics.markers import HAND_MARKERS, WRIST, display_name
from kinematics.osim_validate import compare_in_hand, load_model, play
from kinematics.simulate import simulate_session

osim = pytest.importorskip("opensim")

SIDES = ["right", "left"]
CMC34 = [False, True]  # omit the CMC3/CMC4 markers
HAND_BODIES = {f"metacarpal{f}" for f in range(1, 6)} | {f"proximal{f}" for f in range(1, 6)}
HAND_BODIES |= {f"middle{f}" for f in range(2, 6)} | {f"distal{f}" for f in range(1, 6)}
ARM_BODIES = {"thorax", "humerus_elevation", "humerus", "forearm"}
COORDINATES = PLACEMENT_COORDINATES + angles.MOT_ARM_COLUMNS + angles.MOT_HAND_COLUMNS
MIRROR_LAB = np.array([1.0, -1.0, 1.0])  # the plane the pipeline mirrors left hands through


@pytest.fixture(autouse=True, scope="module")
def quiet_opensim():
    osim.Logger.removeFileSink()  # no opensim.log in the working folder
    level = osim.Logger.getLevelString()
    osim.Logger.setLevelString("Warn")
    yield
    osim.Logger.setLevelString(level)


@cache
def session(hand: str, omit_cmc34: bool, noise_mm: float = 0.0, seed: int = 0):
    sim = simulate_session(
        seed=seed, hand=hand, omit_cmc34=omit_cmc34, noise_mm=noise_mm, axial=False
    )
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], pipeline.ProcessOptions())
    return sim, result


def model_file(tmp_path: Path, hand: str, omit_cmc34: bool) -> Path:
    return write_osim(tmp_path / "model.osim", session(hand, omit_cmc34)[1])


def measured_markers(result: pipeline.SessionResult) -> dict[str, np.ndarray]:
    task = result.tasks[0]
    return {
        display_name(n, result.side): p
        for n, p in task.markers.items()
        if task.qc["cmc34"].get(n) != "interpolated"
    }


def mot_values(result: pipeline.SessionResult) -> tuple[tuple[str, ...], np.ndarray]:
    table = result.tasks[0].angles
    return table.mot_columns, table.values[:, [table.names.index(c) for c in table.mot_columns]]


def hand_names(names) -> list[str]:
    return [n for n in names if n[1:] not in WRIST]


def rigid_fit_residual(source: np.ndarray, target: np.ndarray) -> float:
    """Largest residual (same units) of the best proper rigid motion source (k,3) -> target."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - cs).T @ (target - ct))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return float(np.abs((source - cs) @ r.T + ct - target).max())


# --- the model in OpenSim ----------------------------------------------------------------


@pytest.mark.parametrize("omit_cmc34", CMC34)
@pytest.mark.parametrize("hand", SIDES)
def test_the_model_loads_and_initialises_in_opensim(tmp_path, hand, omit_cmc34):
    model = osim.Model(str(model_file(tmp_path, hand, omit_cmc34)))
    model.initSystem()

    coords = model.getCoordinateSet()
    assert sorted(coords.get(i).getName() for i in range(coords.getSize())) == sorted(COORDINATES)
    bodies = model.getBodySet()
    assert {bodies.get(i).getName() for i in range(bodies.getSize())} == HAND_BODIES | ARM_BODIES
    expected = {
        display_name(n, hand): MARKER_BODIES[n]
        for n in HAND_MARKERS
        if not (omit_cmc34 and n in ("CMC3", "CMC4"))
    }
    marker_set = model.getMarkerSet()
    found = {
        marker_set.get(i).getName(): marker_set.get(i).getParentFrame().getName()
        for i in range(marker_set.getSize())
    }
    assert found == expected
    assert model.getName() == ("SIM01_left_mirrored" if hand == "left" else "SIM01_right")


@pytest.mark.parametrize("omit_cmc34", CMC34)
@pytest.mark.parametrize("hand", SIDES)
def test_all_coordinates_at_zero_reproduce_the_reference_posture(tmp_path, hand, omit_cmc34):
    _, result = session(hand, omit_cmc34)
    reference = result.reference
    model = osim.Model(str(model_file(tmp_path, hand, omit_cmc34)))
    state = model.initSystem()
    model.realizePosition(state)
    palm = model.getBodySet().get("metacarpal3")
    marker_set = model.getMarkerSet()
    names = [marker_set.get(i).getName() for i in range(marker_set.getSize())]
    canonical = [n[1:] if n[1:] in WRIST else n for n in names]

    # In the palm's frame: the reference posture in metacarpal-3 coordinates, mirrored
    # through the body's sagittal plane (z -> -z) for a left hand.
    flip = np.array([1.0, 1.0, -1.0]) if hand == "left" else np.ones(3)
    to_palm = np.linalg.inv(reference.segment_frames["metacarpal3"])
    for name, canon in zip(names, canonical, strict=True):
        got = marker_set.get(name).findLocationInFrame(state, palm).to_numpy()
        want = flip * (to_palm[:3, :3] @ reference.posture[canon] + to_palm[:3, 3]) / 1000.0
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=name)

    # In ground: a rigid motion away from the posture as measured (left hands mirrored back
    # to the lab's left hand), and for a left hand far from the unmirrored right-hand posture.
    in_ground = np.stack(
        [marker_set.get(n).getLocationInGround(state).to_numpy() * 1000.0 for n in names]
    )
    posture = np.stack([reference.posture[c] for c in canonical])
    as_measured = posture * MIRROR_LAB if hand == "left" else posture
    assert rigid_fit_residual(in_ground, as_measured) < 1e-6
    if hand == "left":
        assert rigid_fit_residual(in_ground, posture) > 5.0


@pytest.mark.parametrize("omit_cmc34", CMC34)
@pytest.mark.parametrize("hand", SIDES)
def test_opensim_reproduces_every_hand_marker_of_a_simulated_grasp(tmp_path, hand, omit_cmc34):
    sim, result = session(hand, omit_cmc34)
    model = load_model(model_file(tmp_path, hand, omit_cmc34))
    columns, values = mot_values(result)
    played = play(model, columns, values)
    measured = measured_markers(result)
    names = hand_names(played)
    assert len(names) == (23 if omit_cmc34 else 25)

    fit = compare_in_hand(played, measured, names=names)
    assert fit.frame_rms_mm.shape == (sim.task.n_frames,)
    assert np.all(fit.frame_rms_mm < 0.5)
    assert np.nanmax(fit.distance_mm) < 1e-6  # exact up to round-off
    # Pairwise distances need no fit at all.
    for a, b in combinations(names, 2):
        d_model = np.linalg.norm(played[a] - played[b], axis=1)
        d_measured = np.linalg.norm(measured[a] - measured[b], axis=1)
        np.testing.assert_allclose(d_model, d_measured, rtol=0, atol=1e-6, err_msg=f"{a}-{b}")
    # The grasp really moved the hand: the fingertip travelled relative to the palm.
    tip = np.linalg.norm(measured["FT3"] - measured["MCP3"], axis=1)
    assert np.ptp(tip) > 20.0


def test_a_model_built_for_the_other_side_does_not_fit(tmp_path):
    """Guards the mirroring: the right model cannot play a left session's markers."""
    _, right = session("right", False)
    _, left = session("left", False)
    model = load_model(write_osim(tmp_path / "model.osim", right))
    columns, values = mot_values(left)
    played = play(model, columns, values)
    fit = compare_in_hand(played, measured_markers(left), names=hand_names(played))
    assert fit.rms_mm > 5.0


def test_axial_rotation_is_what_the_model_cannot_play(tmp_path):
    sim = simulate_session(seed=0, axial=True)
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], pipeline.ProcessOptions())
    model = load_model(write_osim(tmp_path / "model.osim", result))
    played = play(model, *mot_values(result))
    fit = compare_in_hand(played, measured_markers(result), names=hand_names(played))
    assert fit.rms_mm > 0.5
    thumb = fit.distance_mm[:, fit.markers.index("FT1")]
    index = fit.distance_mm[:, fit.markers.index("FT2")]
    assert thumb.max() > 5.0 and index.max() < 1e-6  # CMC1 rotates axially, the index not


def test_coordinate_ranges_are_wide_and_unclamped(tmp_path):
    model = load_model(model_file(tmp_path, "right", False))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    for name in COORDINATES:
        c = coords.get(name)
        assert c.getRangeMin() <= -np.pi + 1e-9 and c.getRangeMax() >= np.pi - 1e-9, name
        assert not c.getDefaultClamped(), name
        c.setValue(state, 4.0, False)  # beyond the range: kept, not clamped
        assert c.getValue(state) == 4.0


# --- the file itself -----------------------------------------------------------------------


def test_hand_joints_turn_about_z_then_x_from_the_reference_transform(tmp_path):
    _, result = session("right", False)
    root = ET.parse(model_file(tmp_path, "right", False)).getroot()
    assert root.tag == "OpenSimDocument" and int(root.get("Version")) >= 40000
    joints = {j.get("name"): j for j in root.iter("CustomJoint")}
    for joint, proximal, distal, _ in JOINTS:
        j = joints[joint.lower()]
        offset = j.find("frames/PhysicalOffsetFrame")
        assert j.findtext("socket_parent_frame") == offset.get("name")
        parent_body = "forearm" if proximal == "wrist" else proximal
        assert offset.findtext("socket_parent") == f"/bodyset/{parent_body}"
        assert j.findtext("socket_child_frame") == f"/bodyset/{distal}"
        axes = {t.get("name"): t for t in j.iter("TransformAxis")}
        assert axes["rotation1"].findtext("axis") == "0 0 1"
        assert axes["rotation2"].findtext("axis") == "1 0 0"
        flexion, abduction = axes["rotation1"], axes["rotation2"]
        if joint != "WRIST":
            assert flexion.findtext("coordinates") == f"{joint.lower()}_flexion"
            has_abduction = f"{joint.lower()}_abduction" in angles.MOT_HAND_COLUMNS
            assert abduction.findtext("coordinates") == (
                f"{joint.lower()}_abduction" if has_abduction else ""
            )
        t_ref = result.reference.joint_transforms[joint]
        a, b, c = (float(v) for v in offset.findtext("orientation").split())
        rotation = rot(0, a) @ rot(1, b) @ rot(2, c)  # OpenSim: body-fixed X-Y-Z
        np.testing.assert_allclose(rotation, t_ref[:3, :3], atol=1e-14)
        translation = [float(v) for v in offset.findtext("translation").split()]
        np.testing.assert_allclose(translation, t_ref[:3, 3] / 1000.0, atol=1e-15)


def rot(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out = np.eye(3)
    out[i, i] = out[j, j] = c
    out[i, j], out[j, i] = -s, s
    return out


def test_the_left_model_is_named_and_flagged_as_mirrored(tmp_path):
    left = model_file(tmp_path, "left", False).read_text(encoding="utf-8")
    assert "LEFT HAND, MIRRORED" in left
    model = ET.fromstring(left).find("Model")
    assert model.get("name") == "SIM01_left_mirrored"
    assert "mirrored" in model.findtext("credits")
    mcp2 = next(j for j in ET.fromstring(left).iter("CustomJoint") if j.get("name") == "mcp2")
    axes = {t.get("name"): t.findtext("axis") for t in mcp2.iter("TransformAxis")}
    assert axes["rotation1"] == "0 0 1" and axes["rotation2"] == "-1 0 0"
    right = tmp_path / "r.osim"
    write_osim(right, session("right", False)[1])
    assert "MIRRORED" not in right.read_text(encoding="utf-8")


def test_the_model_uses_only_analytic_geometry(tmp_path):
    text = model_file(tmp_path, "right", False).read_text(encoding="utf-8")
    root = ET.fromstring(text)
    assert not list(root.iter("Mesh")) and "mesh_file" not in text
    kinds = {g.tag for a in root.iter("attached_geometry") for g in a}
    assert kinds == {"Cylinder", "Ellipsoid", "Brick"}


def test_segment_sizes_come_from_the_subjects_markers(tmp_path):
    _, result = session("right", False)
    p = result.reference.posture
    root = ET.parse(model_file(tmp_path, "right", False)).getroot()
    body = next(b for b in root.iter("Body") if b.get("name") == "proximal2")
    half = float(next(body.iter("Cylinder")).findtext("half_height"))
    assert half * 2000.0 == pytest.approx(np.linalg.norm(p["MCP2"] - p["PIP2"]), abs=1e-9)


def test_writing_a_model_does_not_need_opensim(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "opensim", None)  # any import of it now fails
    path = write_osim(tmp_path / "model.osim", session("right", False)[1])
    assert path.stat().st_size > 10_000


# --- the simulator's axial switch --------------------------------------------------------


def test_simulate_axial_false_holds_every_axial_rotation_at_zero():
    free = simulate_session(seed=7)
    held = simulate_session(seed=7, axial=False)
    axial = [a.name for a in angles.HAND_ANGLES if a.kind == "axial"]
    assert max(np.abs(free.true_angles[n]).max() for n in axial) > 5.0
    for name in axial:
        assert not held.true_angles[name].any(), name
    for name in ("mcp2_flexion", "cmc1_abduction", "uji_wrist_flexion", "shoulder_plane"):
        np.testing.assert_array_equal(held.true_angles[name], free.true_angles[name])
    assert held.params["axial"] is False and free.params["axial"] is True
