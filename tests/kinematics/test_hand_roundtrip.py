"""Known angles -> markers (our forward-kinematics simulator) -> recovered angles."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinematics import angles, pipeline
from kinematics.capture import Capture
from kinematics.simulate import simulate_session

TOLERANCE_DEG = 0.01
OPTIONS = pipeline.ProcessOptions()
HAND_COLUMNS = [a.name for a in angles.HAND_ANGLES]


def _process(sim, options=OPTIONS, task=None):
    result = pipeline.process_session(sim.ref1, sim.ref2, [task or sim.task], options)
    return result.tasks[0].angles


def _errors(table, truth, names):
    return {n: float(np.nanmax(np.abs(table.column(n) - truth[n]))) for n in names}


def _with_gap(capture: Capture, marker: str, frames: slice) -> Capture:
    """The capture with ``marker`` missing over ``frames``."""
    markers = tuple(
        replace(ch, values=_blanked(ch.values, frames)) if ch.name == marker else ch
        for ch in capture.markers
    )
    return replace(capture, markers=markers)


def _blanked(values: np.ndarray, frames: slice) -> np.ndarray:
    out = values.copy()
    out[frames] = np.nan
    return out


def _moved(capture: Capture, transform) -> Capture:
    markers = tuple(replace(ch, values=transform(ch.values)) for ch in capture.markers)
    return replace(capture, markers=markers)


@pytest.mark.parametrize("hand", ["right", "left"])
@pytest.mark.parametrize("seed", [0, 1])
def test_every_finger_and_thumb_angle_comes_back_to_a_hundredth_of_a_degree(hand, seed):
    sim = simulate_session(seed=seed, hand=hand)
    table = _process(sim)
    errors = _errors(table, sim.true_angles, HAND_COLUMNS)
    assert max(errors.values()) < TOLERANCE_DEG, errors
    # The grasp really moves: flexions of tens of degrees were recovered, not zeros.
    assert np.nanmax(np.abs(table.column("pip3_flexion"))) > 10
    assert np.nanmax(np.abs(table.column("cmc1_flexion"))) > 5


def test_the_arm_columns_are_the_model_outputs_and_lead_the_mot():
    sim = simulate_session(seed=2)
    table = _process(sim)
    assert table.mot_columns[:7] == angles.MOT_ARM_COLUMNS
    assert table.mot_columns[7:] == angles.MOT_HAND_COLUMNS
    for name in angles.MOT_ARM_COLUMNS:
        np.testing.assert_allclose(table.column(name), sim.true_angles[name], atol=1e-9)


@pytest.mark.parametrize("hand", ["right", "left"])
def test_every_angle_is_zero_when_the_task_is_the_reference_posture(hand):
    sim = simulate_session(seed=4, hand=hand, posture="reference")
    table = _process(sim)
    values = np.stack([table.column(n) for n in HAND_COLUMNS])
    assert np.nanmax(np.abs(values)) < 1e-9


def test_angles_do_not_change_under_a_rigid_motion_of_all_markers():
    sim = simulate_session(seed=5)
    rot = Rotation.from_euler("xyz", [40, -70, 125], degrees=True).as_matrix()
    shift = np.array([1200.0, -340.0, 95.0])
    moved = {
        "ref1": _moved(sim.ref1, lambda v: v @ rot.T + shift),
        "ref2": _moved(sim.ref2, lambda v: v @ rot.T - shift),
        "task": _moved(sim.task, lambda v: v @ rot.T),
    }
    before = _process(sim)
    after = pipeline.process_session(moved["ref1"], moved["ref2"], [moved["task"]], OPTIONS)
    np.testing.assert_allclose(after.tasks[0].angles.values, before.values, atol=1e-9)


def test_interpolated_cmc3_cmc4_change_nothing_when_they_lie_on_the_interpolation_line():
    with_markers = _process(simulate_session(seed=6))
    without = _process(simulate_session(seed=6, omit_cmc34=True))
    forced = _process(simulate_session(seed=6), replace(OPTIONS, cmc34="interpolate"))
    np.testing.assert_allclose(without.values, with_markers.values, atol=1e-9)
    np.testing.assert_allclose(forced.values, with_markers.values, atol=1e-9)


def test_measured_mode_refuses_a_session_without_cmc3_cmc4():
    sim = simulate_session(seed=6, omit_cmc34=True)
    with pytest.raises(pipeline.KinematicsInputError, match="CMC3"):
        _process(sim, replace(OPTIONS, cmc34="measured"))


def test_cmc4_cmc5_motion_is_recovered_within_the_reported_accuracy():
    """CMC4/CMC5 flexion moves MCP4/MCP5 and so the aux vectors of metacarpals 3-5: the
    method is approximate there. The errors stay bounded; figures are in the benchmarks."""
    sim = simulate_session(seed=0, cmc45_amplitude_deg=4.0)
    table = _process(sim)
    errors = _errors(table, sim.true_angles, HAND_COLUMNS)
    untouched = [
        n for n in HAND_COLUMNS if n.startswith(("cmc1", "mcp1", "ip1", "mcp2", "pip2", "dip2"))
    ]
    assert max(errors[n] for n in untouched) < TOLERANCE_DEG
    assert errors["cmc4_flexion"] < 1.0 and errors["cmc5_flexion"] < 1.0
    assert max(errors.values()) < 6.0


def test_the_thumb_metacarpal_is_exact_with_mcp1b_off_the_plane_normal():
    sim = simulate_session(seed=1, mcp1b_angle_deg=25.0)
    table = _process(sim)
    errors = _errors(
        table,
        sim.true_angles,
        ["cmc1_flexion", "cmc1_abduction", "cmc1_rotation", "mcp1_flexion", "mcp1_abduction"],
    )
    assert max(errors.values()) < TOLERANCE_DEG, errors


def test_missing_samples_give_nan_angles_only_where_their_markers_are_used():
    sim = simulate_session(seed=7)
    task = _with_gap(sim.task, "PIP2", slice(50, 80))
    table = _process(sim, task=task)
    assert np.isnan(table.column("pip2_flexion")[50:80]).all()
    assert np.isnan(table.column("mcp2_flexion")[50:80]).all()
    assert not np.isnan(table.column("pip3_flexion")).any()
    assert not np.isnan(table.column("cmc1_flexion")).any()


def test_filled_samples_are_flagged_on_every_angle_that_uses_the_marker():
    sim = simulate_session(seed=7)
    task = _with_gap(sim.task, "MCP3", slice(100, 105))
    table = _process(sim, task=task)
    flags = dict(zip(table.names, table.filled.T, strict=True))
    # MCP3 is on metacarpal 3/proximal 3 and in the aux vectors of fingers 2 and 4; CMC1
    # uses the index metacarpal, whose aux is MCP2 - MCP3.
    for name in (
        "mcp3_flexion",
        "pip3_flexion",
        "mcp2_flexion",
        "mcp4_abduction",
        "cmc4_flexion",
        "uji_wrist_flexion",
        "cmc1_flexion",
    ):
        assert flags[name][100:105].all() and flags[name].sum() == 5, name
    for name in ("mcp5_flexion", "pip5_flexion", "ip1_flexion", "mcp1_flexion", "shoulder_plane"):
        assert not flags[name].any(), name
    # The spline fill is close to the truth on this smooth motion.
    assert np.max(np.abs(table.column("mcp3_flexion") - sim.true_angles["mcp3_flexion"])) < 0.5


def test_with_a_low_pass_the_fill_flags_cover_the_frames_the_filter_spreads_the_fill_over():
    sim = simulate_session(seed=7)
    task = _with_gap(sim.task, "FT4", slice(100, 105))
    table = _process(sim, replace(OPTIONS, lowpass_hz=10.0), task=task)
    flags = table.filled[:, table.names.index("dip4_flexion")]
    reach = 5  # ceil(100 Hz / (2 * 10 Hz)) frames each side
    assert flags[100 - reach : 105 + reach].all()
    assert flags.sum() == 5 + 2 * reach
    assert not table.filled[:, table.names.index("pip4_flexion")].any()


def test_angles_do_not_change_when_the_files_give_positions_in_metres(tmp_path):
    from kinematics.io import read_capture, write_vicon_csv

    sim = simulate_session(seed=8)
    read = {}
    for role in ("ref1", "ref2", "task"):
        capture = getattr(sim, role)
        metres = _moved(capture, lambda v: v / 1000.0)
        path = tmp_path / capture.source
        write_vicon_csv(path, metres, decimals=9, newline="\n")
        text = path.read_text()
        head, sep, body = text.partition("Trajectories")
        lines = body.split("\n")
        assert set(lines[4].strip(",").split(",")) == {"mm"}  # the units row
        lines[4] = lines[4].replace("mm", "m")
        path.write_text(head + sep + "\n".join(lines))
        read[role] = read_capture(path)
        assert read[role].units == "m"
    in_metres = pipeline.process_session(read["ref1"], read["ref2"], [read["task"]], OPTIONS)
    np.testing.assert_allclose(in_metres.tasks[0].angles.values, _process(sim).values, atol=1e-4)


@pytest.mark.parametrize("hand", ["right", "left"])
def test_a_marker_missing_blanks_exactly_the_joints_built_on_it(hand):
    from kinematics.hand import JOINT_MARKERS, JOINTS, angle_names

    sim = simulate_session(seed=6, hand=hand, duration_s=2.0)
    frames = slice(40, 60)
    # Longer than the default max gap, so the marker stays missing.
    table = _process(sim, replace(OPTIONS, max_gap=5), _with_gap(sim.task, "PIP2", frames))
    inside = np.zeros(table.values.shape[0], bool)
    inside[frames] = True
    outside = ~inside
    for joint, _, _, _ in JOINTS:
        for name in angle_names(joint):
            column = table.column(name)
            assert np.isfinite(column[outside]).all(), name
            if "PIP2" in JOINT_MARKERS[joint]:
                assert np.isnan(column[inside]).all(), name
            else:
                assert np.isfinite(column[inside]).all(), name
