"""The compiled angle kernel against the same computation written with numpy arrays.

The reference path builds every segment frame with :func:`kinematics.frames.axes_from`
(time-first numpy), composes ``(R_prox @ R_ref)^T @ R_dist`` with ``einsum`` and decomposes
it with :func:`kinematics.euler.decompose_zxy`, which is itself checked against scipy.
"""

import numpy as np
import pytest

from kinematics import euler, parallel, pipeline
from kinematics.frames import (
    THUMB_SEGMENTS,
    VECTOR_AUX_SEGMENTS,
    Z_AUX_SEGMENTS,
    axes_from,
    mirror,
)
from kinematics.hand import JOINTS, PARALLEL_FRAMES, TRIG_FRAMES, angle_names, hand_angles
from kinematics.simulate import simulate_session


def _numpy_frames(points, thumb):
    frames = {}
    for s, (prox, dist, head, tail) in VECTOR_AUX_SEGMENTS.items():
        frames[s] = axes_from(points[prox] - points[dist], points[head] - points[tail])
    for s, (prox, dist) in THUMB_SEGMENTS.items():
        r = axes_from(points[prox] - points[dist], points["MCP1B"] - points["MCP1A"])
        c, si = np.cos(thumb.psi[s]), np.sin(thumb.psi[s])
        x, z = r[..., 0].copy(), r[..., 2].copy()
        r[..., 0], r[..., 2] = c * x - si * z, si * x + c * z
        frames[s] = r
    for s, (prox, dist, parent) in Z_AUX_SEGMENTS.items():
        frames[s] = axes_from(points[prox] - points[dist], frames[parent][..., 2])
    return frames


def _numpy_angles(points, reference):
    frames = _numpy_frames(points, reference.thumb)
    out = {}
    for joint, prox, dist, _ in JOINTS:
        r_ref = reference.joint_transforms[joint][:3, :3]
        a = np.einsum("tij,jk->tik", frames[prox], r_ref)
        r = np.einsum("tji,tjk->tik", a, frames[dist])
        gamma, alpha, beta, _ = euler.decompose_zxy(r)
        for name, value in zip(angle_names(joint), (gamma, alpha, beta), strict=True):
            out[name] = np.degrees(value)
    return out


@pytest.mark.parametrize("hand", ["right", "left"])
def test_the_kernel_gives_the_numpy_composition_and_decomposition(hand):
    sim = simulate_session(seed=7, hand=hand, noise_mm=0.5, duration_s=4.0)
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], pipeline.ProcessOptions())
    points = {n: np.array(p) for n, p in result.tasks[0].markers.items()}
    points["IP1"][100:110] = np.nan  # missing samples flow through as NaN
    left = result.side == "left"
    got = hand_angles(points, result.reference, mirror=left)
    expected = _numpy_angles(mirror(points) if left else points, result.reference)
    assert set(got.values) == set(expected)
    for name, value in expected.items():
        np.testing.assert_allclose(got.values[name], value, atol=1e-9, err_msg=name)
    assert np.isnan(got.values["mcp1_flexion"][100:110]).all()
    # The table is not trivial: the fingers flex by tens of degrees.
    assert np.nanmax(np.abs(got.values["pip3_flexion"])) > 10


def test_the_kernel_handles_a_capture_shorter_than_its_block_and_an_empty_one():
    sim = simulate_session(seed=8, duration_s=1.0)
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], pipeline.ProcessOptions())
    points = result.tasks[0].markers
    for n in (0, 1, 3):
        short = {k: v[:n] for k, v in points.items()}
        got = hand_angles(short, result.reference)
        expected = _numpy_angles(short, result.reference)
        for name, value in expected.items():
            assert got.values[name].shape == (n,)
            np.testing.assert_allclose(got.values[name], value, atol=1e-9, err_msg=name)


@pytest.mark.parametrize("hand", ["right", "left"])
def test_a_long_task_on_several_threads_gives_the_numbers_of_one_thread(monkeypatch, hand):
    sim = simulate_session(seed=9, hand=hand, noise_mm=0.5, duration_s=3.0)
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], pipeline.ProcessOptions())
    short = result.tasks[0].markers
    # Long enough for the threads (and a last range shorter than the others), from the
    # simulated frames in another order; a few missing samples.
    rng = np.random.default_rng(4)
    n = PARALLEL_FRAMES + TRIG_FRAMES + 321
    take = rng.integers(0, len(short["IP1"]), n)
    points = {k: np.array(v[take]) for k, v in short.items()}
    points["IP1"][5000:5010] = np.nan
    left = result.side == "left"
    monkeypatch.setattr(parallel, "THREADS", 4)  # threads even on a one-core machine
    threaded = hand_angles(points, result.reference, mirror=left)
    monkeypatch.setattr(parallel, "THREADS", 1)
    alone = hand_angles(points, result.reference, mirror=left)
    assert set(threaded.values) == set(alone.values)
    for name, value in alone.values.items():
        np.testing.assert_array_equal(threaded.values[name], value, err_msg=name)
    for joint, flags in alone.singular.items():
        np.testing.assert_array_equal(threaded.singular[joint], flags, err_msg=joint)
    assert np.isnan(threaded.values["ip1_flexion"][5000:5010]).all()
