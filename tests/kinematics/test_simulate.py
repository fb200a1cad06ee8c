"""The synthetic session generator: geometry facts the recovery tests rely on.

These tests check the generator against itself and against the marker construction of
docs/method.md ("Segment frames"), written out here in a few lines; they do not run the recovery.
"""

from __future__ import annotations

import json
from itertools import combinations

import numpy as np
import pytest

from kinematics.angles import HAND_ANGLES, HAND_JOINTS, MOT_ARM_COLUMNS
from kinematics.errors import KinematicsInputError
from kinematics.io.vicon_csv import read_vicon_csv
from kinematics.simulate import (
    SimulatedSession,
    segment_frames_truth,
    simulate_session,
    write_session,
)

FINGERS = (2, 3, 4, 5)
RIGID = {
    "forearm": ("WRC", "WRA", "WRB", "FRA"),
    "palm": ("CMC2", "CMC3", "CMC4", "CMC5", "MCP2", "MCP3"),
    "metacarpal4": ("CMC4", "MCP4"),
    "metacarpal5": ("CMC5", "MCP5"),
    "metacarpal1": ("CMC1", "MCP1A", "MCP1B"),
    "proximal1": ("MCP1A", "IP1"),
    "distal1": ("IP1", "FT1"),
    **{f"proximal{f}": (f"MCP{f}", f"PIP{f}") for f in FINGERS},
    **{f"middle{f}": (f"PIP{f}", f"DIP{f}") for f in FINGERS},
    **{f"distal{f}": (f"DIP{f}", f"FT{f}") for f in FINGERS},
}


def markers(capture) -> dict[str, np.ndarray]:
    """Marker values by name, wrist markers without their side letter."""
    out = {}
    for ch in capture.markers:
        name = ch.name[1:] if ch.name[:1] in "RL" and ch.name[1:3] in ("WR", "FR") else ch.name
        out[name] = ch.values
    return out


def zxy_deg(rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = rotation
    alpha = np.arcsin(np.clip(r[..., 2, 1], -1.0, 1.0))
    beta = np.arctan2(-r[..., 2, 0], r[..., 2, 2])
    gamma = np.arctan2(-r[..., 0, 1], r[..., 1, 1])
    return np.degrees(gamma), np.degrees(alpha), np.degrees(beta)


def angle_names(joint: str) -> tuple[str, str, str]:
    low = "uji_wrist" if joint == "WRIST" else joint.lower()
    middle = "deviation" if joint == "WRIST" else "abduction"
    return f"{low}_flexion", f"{low}_{middle}", f"{low}_rotation"


def compensated_angles(sim: SimulatedSession, capture: str) -> dict[str, np.ndarray]:
    """ZXY angles of T_ref⁻¹·T from the true frames (T_ref from Ref1 or Ref2)."""
    frames = segment_frames_truth(sim, capture)
    out = {}
    for joint, prox, dist, ref in HAND_JOINTS:
        ref_frames = segment_frames_truth(sim, ref.lower())
        t_ref = np.linalg.inv(ref_frames[prox][0]) @ ref_frames[dist][0]
        t = np.linalg.inv(frames[prox]) @ frames[dist]
        out.update(zip(angle_names(joint), zxy_deg(np.linalg.inv(t_ref) @ t), strict=True))
    return out


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rebuilt_frame(proximal, distal, aux) -> np.ndarray:
    y = unit(proximal - distal)
    x = unit(np.cross(y, aux))
    return np.stack([x, y, np.cross(x, y)], axis=-1)


@pytest.fixture(scope="module")
def sim() -> SimulatedSession:
    return simulate_session(seed=7)


def test_markers_on_one_rigid_segment_keep_their_distances_over_time():
    sim = simulate_session(seed=2, cmc45_amplitude_deg=8.0, mcp1b_angle_deg=25.0)
    m = markers(sim.task)
    for segment, names in RIGID.items():
        for a, b in combinations(names, 2):
            d = np.linalg.norm(m[a] - m[b], axis=1)
            assert np.ptp(d) < 1e-9, (segment, a, b, np.ptp(d))


def test_segment_lengths_are_the_same_in_the_references_and_the_task(sim):
    per_capture = [markers(c) for c in (sim.ref1, sim.ref2, sim.task)]
    for names in RIGID.values():
        for a, b in combinations(names, 2):
            d = [np.linalg.norm(m[a][0] - m[b][0]) for m in per_capture]
            assert np.ptp(d) < 1e-9


def test_cmc3_and_cmc4_lie_where_interpolation_puts_them_by_default(sim):
    for capture in (sim.ref1, sim.ref2, sim.task):
        m = markers(capture)
        np.testing.assert_allclose(m["CMC3"], m["CMC2"] + (m["CMC5"] - m["CMC2"]) / 3, atol=1e-9)
        np.testing.assert_allclose(
            m["CMC4"], m["CMC2"] + 2 * (m["CMC5"] - m["CMC2"]) / 3, atol=1e-9
        )


def test_cmc34_offset_moves_cmc3_and_cmc4_that_far_dorsally_off_the_line():
    sim = simulate_session(seed=7, cmc34_offset_mm=6.0)
    for capture in ("ref1", "ref2", "task"):
        m = markers(getattr(sim, capture))
        volar = segment_frames_truth(sim, capture)["metacarpal2"][:, :3, 0]
        for f, w in ((3, 1 / 3), (4, 2 / 3)):
            off = m[f"CMC{f}"] - (m["CMC2"] + w * (m["CMC5"] - m["CMC2"]))
            # Default metacarpals are parallel, so metacarpal 2's X is their common volar axis.
            np.testing.assert_allclose(off, -6.0 * volar, atol=1e-9)


def test_the_ref2_thumb_lies_in_a_plane_whose_oriented_normal_is_the_metacarpal_z(sim):
    m = {k: v[0] for k, v in markers(sim.ref2).items()}
    points = np.stack([m["CMC1"], m["MCP1A"], m["IP1"], m["FT1"]])
    _, singular, vt = np.linalg.svd(points - points.mean(axis=0))
    normal = vt[2]
    if normal @ np.cross(m["MCP1A"] - m["CMC1"], m["FT1"] - m["IP1"]) < 0:
        normal = -normal
    assert singular[2] < 1e-9 and singular[1] > 0.1 * singular[0]  # planar, clearly curled
    thumb_z = segment_frames_truth(sim, "ref2")["metacarpal1"][0, :3, 2]
    np.testing.assert_allclose(normal, thumb_z, atol=1e-12)
    np.testing.assert_allclose(unit(m["MCP1B"] - m["MCP1A"]), thumb_z, atol=1e-12)


def test_mcp1b_angle_turns_mcp1b_about_the_thumb_metacarpal_axis():
    sim = simulate_session(seed=7, mcp1b_angle_deg=30.0)
    m = markers(sim.task)
    h = segment_frames_truth(sim)["metacarpal1"]
    local = np.einsum("nji,nj->ni", h[:, :3, :3], m["MCP1B"] - m["MCP1A"])
    np.testing.assert_allclose(local, np.tile([6.0, 0.0, 6.0 * np.sqrt(3)], (len(h), 1)), atol=1e-9)


def test_the_true_frames_reproduce_the_true_angles_through_reference_compensation(sim):
    recovered = compensated_angles(sim, "task")
    for name, values in recovered.items():
        np.testing.assert_allclose(values, sim.true_angles[name], atol=1e-9, err_msg=name)


def test_the_references_hold_the_joints_they_calibrate_at_zero(sim):
    ref1 = compensated_angles(sim, "ref1")
    ref2 = compensated_angles(sim, "ref2")
    for joint, _, _, ref in HAND_JOINTS:
        for name in angle_names(joint):
            assert sim.reference_angles[ref.lower()][name] == 0.0
            own, other = (ref1, ref2) if ref == "Ref1" else (ref2, ref1)
            np.testing.assert_allclose(own[name], 0.0, atol=1e-9)
            other_name = "ref2" if ref == "Ref1" else "ref1"
            np.testing.assert_allclose(
                other[name], sim.reference_angles[other_name][name], atol=1e-9
            )
    assert sim.reference_angles["ref2"]["pip3_flexion"] > 0  # fingers slightly flexed in Ref2


def test_every_angle_is_zero_when_the_task_is_the_reference_posture():
    sim = simulate_session(seed=4, posture="reference")
    for a in HAND_ANGLES:
        np.testing.assert_array_equal(sim.true_angles[a.name], 0.0)
    for name, values in compensated_angles(sim, "task").items():
        np.testing.assert_allclose(values, 0.0, atol=1e-9, err_msg=name)
    travel = np.ptp(markers(sim.task)["WRC"], axis=0)
    assert np.linalg.norm(travel) > 300.0  # the hand still moves in the lab


def test_the_default_geometry_is_what_the_marker_construction_rebuilds(sim):
    """Every finger, palm and wrist frame is the one docs/method.md builds from its markers."""
    m = markers(sim.task)
    frames = segment_frames_truth(sim)
    aux = {
        2: m["MCP2"] - m["MCP3"],
        3: m["MCP2"] - m["MCP4"],
        4: m["MCP3"] - m["MCP5"],
        5: m["MCP4"] - m["MCP5"],
    }
    wrist_y = frames["wrist"][:, :3, 3] - (m["FRA"] - m["WRC"])
    expected = {"wrist": rebuilt_frame(m["WRC"], wrist_y, m["WRA"] - m["WRB"])}
    for f in FINGERS:
        expected[f"metacarpal{f}"] = rebuilt_frame(m[f"CMC{f}"], m[f"MCP{f}"], aux[f])
        expected[f"proximal{f}"] = rebuilt_frame(m[f"MCP{f}"], m[f"PIP{f}"], aux[f])
        z = expected[f"proximal{f}"][..., 2]
        expected[f"middle{f}"] = rebuilt_frame(m[f"PIP{f}"], m[f"DIP{f}"], z)
        expected[f"distal{f}"] = rebuilt_frame(m[f"DIP{f}"], m[f"FT{f}"], z)
    expected["metacarpal1"] = rebuilt_frame(m["CMC1"], m["MCP1A"], m["MCP1B"] - m["MCP1A"])
    expected["proximal1"] = rebuilt_frame(m["MCP1A"], m["IP1"], m["MCP1B"] - m["MCP1A"])
    expected["distal1"] = rebuilt_frame(m["IP1"], m["FT1"], expected["proximal1"][..., 2])
    assert set(expected) == set(frames)
    for name, rotation in expected.items():
        np.testing.assert_allclose(frames[name][:, :3, :3], rotation, atol=1e-9, err_msg=name)


def test_true_frames_are_rigid_transforms_with_origins_at_the_proximal_markers(sim):
    m = markers(sim.task)
    frames = segment_frames_truth(sim)
    origins = {"wrist": "WRC", "metacarpal1": "CMC1", "proximal1": "MCP1A", "distal1": "IP1"}
    for f in FINGERS:
        origins |= {
            f"metacarpal{f}": f"CMC{f}",
            f"proximal{f}": f"MCP{f}",
            f"middle{f}": f"PIP{f}",
            f"distal{f}": f"DIP{f}",
        }
    for name, h in frames.items():
        assert h.shape == (sim.task.n_frames, 4, 4)
        rotation = h[:, :3, :3]
        gram = rotation @ rotation.transpose(0, 2, 1)
        np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(rotation), 1.0, atol=1e-12)
        np.testing.assert_allclose(h[:, :3, 3], m[origins[name]], atol=1e-12)


def test_a_right_hand_frame_is_volar_proximal_radial(sim):
    frames = segment_frames_truth(sim, "ref1")
    m = {k: v[0] for k, v in markers(sim.ref1).items()}
    x, y, z = frames["metacarpal3"][0, :3, :3].T
    assert (m["CMC3"] - m["MCP3"]) @ y > 0.99 * np.linalg.norm(m["CMC3"] - m["MCP3"])
    assert (m["MCP2"] - m["MCP5"]) @ z > 0  # index is radial
    assert (m["FT1"] - m["CMC1"]) @ x > -50.0  # the thumb is not far dorsal of the palm
    assert (m["WRA"] - m["WRB"]) @ z > 0


def test_a_left_hand_is_the_mirror_image_of_the_right_hand():
    right, left = simulate_session(seed=5), simulate_session(seed=5, hand="left")
    for which in ("ref1", "ref2", "task"):
        r, lft = markers(getattr(right, which)), markers(getattr(left, which))
        assert set(r) == set(lft)
        for name in r:
            np.testing.assert_allclose(lft[name], r[name] * [-1.0, 1.0, 1.0], atol=1e-12)
        names = sorted(r)
        for a, b in combinations(names, 2):
            np.testing.assert_allclose(
                np.linalg.norm(lft[a] - lft[b], axis=1),
                np.linalg.norm(r[a] - r[b], axis=1),
                atol=1e-9,
            )
    labels = {ch.name for ch in left.task.markers}
    assert {"LWRA", "LWRB", "LWRC", "LFRA"} <= labels and not any(
        n.startswith("RWR") for n in labels
    )
    assert {ch.name for ch in left.task.model_outputs} == {
        "LShoulderAngles",
        "LElbowAngles",
        "LWristAngles",
    }
    for name in right.true_angles:
        np.testing.assert_array_equal(left.true_angles[name], right.true_angles[name])


def test_left_hand_frames_keep_flexion_and_negate_abduction_and_axial_angles():
    left = simulate_session(seed=5, hand="left")
    recovered = compensated_angles(left, "task")
    for name, values in recovered.items():
        sign = 1.0 if name.endswith("_flexion") else -1.0
        np.testing.assert_allclose(values, sign * left.true_angles[name], atol=1e-9, err_msg=name)


def test_omit_cmc34_drops_cmc3_and_cmc4_from_every_capture():
    full, sim = simulate_session(seed=1), simulate_session(seed=1, omit_cmc34=True)
    for which in ("ref1", "ref2", "task"):
        names = {ch.name for ch in getattr(sim, which).markers}
        assert names == {ch.name for ch in getattr(full, which).markers} - {"CMC3", "CMC4"}


def test_the_same_seed_gives_the_same_session_and_another_seed_another_subject():
    a, b = simulate_session(seed=3, noise_mm=0.5), simulate_session(seed=3, noise_mm=0.5)
    c = simulate_session(seed=4, noise_mm=0.5)
    for ca, cb, cc in zip(a.task.markers, b.task.markers, c.task.markers, strict=True):
        np.testing.assert_array_equal(ca.values, cb.values)
        assert not np.allclose(ca.values, cc.values)
    assert a.params == b.params and a.params["geometry"] != c.params["geometry"]
    json.dumps(a.params)


def test_static_captures_get_independent_noise_in_every_frame():
    clean, noisy = simulate_session(seed=6), simulate_session(seed=6, noise_mm=0.5)
    diff = np.stack(
        [n.values - c.values for n, c in zip(noisy.ref1.markers, clean.ref1.markers, strict=True)]
    )
    assert diff.shape[1] == 60
    assert 0.45 < diff.std() < 0.55
    assert np.all(np.ptp(diff, axis=1) > 0)  # every marker moves from frame to frame


def test_the_task_carries_the_vicon_arm_outputs(sim):
    outputs = {ch.name: ch for ch in sim.task.model_outputs}
    assert set(outputs) == {"RShoulderAngles", "RElbowAngles", "RWristAngles"}
    for ch in outputs.values():
        assert ch.units == "deg" and ch.label == f"SIM01:{ch.name}"
        assert ch.values.shape == (sim.task.n_frames, 3) and np.all(np.isfinite(ch.values))
    wrist = outputs["RWristAngles"].values
    np.testing.assert_array_equal(wrist[:, 0], sim.true_angles["uji_wrist_flexion"])
    np.testing.assert_array_equal(wrist[:, 2], sim.true_angles["uji_wrist_deviation"])
    columns = {
        "shoulder_plane": ("RShoulderAngles", 0),
        "shoulder_elevation": ("RShoulderAngles", 1),
        "shoulder_rotation": ("RShoulderAngles", 2),
        "elbow_flexion": ("RElbowAngles", 0),
        "pro_sup": ("RElbowAngles", 1),
        "wrist_flexion": ("RWristAngles", 0),
        "wrist_deviation": ("RWristAngles", 2),
    }
    for name, (output, k) in columns.items():
        np.testing.assert_array_equal(sim.true_angles[name], outputs[output].values[:, k])
    assert sim.ref1.model_outputs == () and sim.ref2.model_outputs == ()


def test_captures_are_shaped_as_a_reader_returns_them(sim):
    assert set(sim.true_angles) == {a.name for a in HAND_ANGLES} | set(MOT_ARM_COLUMNS)
    assert sim.task.n_frames == 300 and sim.ref1.n_frames == sim.ref2.n_frames == 60
    for capture, source in (
        (sim.ref1, "ref1.csv"),
        (sim.ref2, "ref2.csv"),
        (sim.task, "grasp.csv"),
    ):
        assert capture.source == source and capture.format == "vicon-csv"
        assert capture.rate_hz == 100.0 and capture.units == "mm" and capture.first_frame == 1
        assert len(capture.markers) == 4 + 25 and capture.subjects == ["SIM01"]
        for ch in capture.markers:
            assert ch.label == f"SIM01:{ch.name}" and ch.values.shape == (capture.n_frames, 3)
    for values in sim.true_angles.values():
        assert values.shape == (300,)


def test_the_grasp_goes_from_the_reference_to_a_grasp_and_back(sim):
    t = sim.true_angles
    for a in HAND_ANGLES:
        assert abs(t[a.name][0]) < 1e-9 and abs(t[a.name][-1]) < 1e-9
    for f in FINGERS:
        for j in ("mcp", "pip", "dip"):
            assert 10.0 <= t[f"{j}{f}_flexion"].max() <= 80.0
        assert np.abs(t[f"mcp{f}_abduction"]).max() <= 12.0
    for name in ("cmc1_flexion", "cmc1_abduction", "cmc1_rotation"):
        assert np.abs(t[name]).max() >= 10.0
    assert 0 < np.abs(t["uji_wrist_flexion"]).max() <= 20.0
    assert np.all(t["cmc4_flexion"] == 0) and np.all(t["cmc5_flexion"] == 0)
    np.testing.assert_array_equal(t["pip2_abduction"], 0.0)
    np.testing.assert_array_equal(t["mcp3_rotation"], 0.0)
    wrist = segment_frames_truth(sim)["wrist"]
    assert np.linalg.norm(wrist[-1, :3, 3] - wrist[0, :3, 3]) > 300.0
    turn = np.degrees(np.arccos((np.trace(wrist[0, :3, :3].T @ wrist[-1, :3, :3]) - 1) / 2))
    assert turn > 30.0


def test_cmc45_amplitude_drives_cmc4_and_cmc5_flexion():
    sim = simulate_session(seed=7, cmc45_amplitude_deg=8.0)
    assert sim.true_angles["cmc5_flexion"].max() == pytest.approx(8.0, abs=0.05)
    assert sim.true_angles["cmc4_flexion"].max() == pytest.approx(4.0, abs=0.05)
    recovered = compensated_angles(sim, "task")
    np.testing.assert_allclose(
        recovered["cmc5_flexion"], sim.true_angles["cmc5_flexion"], atol=1e-9
    )


@pytest.mark.parametrize(
    "options",
    [
        {"hand": "both"},
        {"posture": "fist"},
        {"rate_hz": 0.0},
        {"noise_mm": -1.0},
        {"duration_s": 0.0},
        {"seed": -1},
        {"cmc34_offset_mm": (1.0, 2.0)},
    ],
)
def test_it_refuses_options_it_cannot_honour(options):
    with pytest.raises(KinematicsInputError):
        simulate_session(**options)


def test_write_session_writes_files_the_reader_reads_back(tmp_path, sim):
    paths = write_session(sim, tmp_path)
    assert {p.name for p in paths.values()} == {
        "ref1.csv",
        "ref2.csv",
        "grasp.csv",
        "grasp_true_angles.csv",
        "simulation.json",
    }
    for role in ("ref1", "ref2", "task"):
        written = getattr(sim, role)
        read = read_vicon_csv(paths[role])
        assert read.rate_hz == written.rate_hz
        np.testing.assert_array_equal(read.frames, written.frames)
        got = {ch.label: ch.values for ch in read.markers}
        for ch in written.markers:
            np.testing.assert_allclose(got[ch.label], ch.values, atol=1e-5)
        outputs = {ch.label: ch.values for ch in read.model_outputs}
        for ch in written.model_outputs:
            np.testing.assert_allclose(outputs[ch.label], ch.values, atol=1e-5)
    table = np.genfromtxt(paths["true_angles"], delimiter=",", names=True)
    assert table.shape == (300,) and table["frame"][0] == 1 and table["time"][1] == 0.01
    np.testing.assert_allclose(table["mcp2_flexion"], sim.true_angles["mcp2_flexion"], atol=1e-9)
    assert json.loads(paths["params"].read_text()) == sim.params
