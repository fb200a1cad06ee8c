"""The model's placement in the lab: the compiled kernel against a plain numpy reference.

The reference below is the placement written with array code only: the model markers posed
by :func:`kinematics.osim_place.model_markers` (4x4 products per joint), a weighted Kabsch
fit by SVD, and scipy's X-Z-Y Euler angles.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinematics import markers, parallel, pipeline
from kinematics.io.osim import session_model
from kinematics.io.osim_model import PLACEMENT_COORDINATES
from kinematics.osim_kernel import (
    FIT_FRAMES,
    PARALLEL_FRAMES,
    coordinate_rows,
    joint_table,
    rigid_fit,
)
from kinematics.osim_place import model_markers, placement, xzy_angles
from kinematics.simulate import simulate_session


def reference_kabsch(source, target, weight):
    """Rotation (n, 3, 3) and translation (n, 3) with target ≈ R source + t, by SVD."""
    total = weight.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cs = np.einsum("nk,nki->ni", weight, source) / total[:, None]
        ct = np.einsum("nk,nki->ni", weight, target) / total[:, None]
    h = np.einsum("nk,nki,nkj->nij", weight, source - cs[:, None], target - ct[:, None])
    bad = ~np.all(np.isfinite(h), axis=(1, 2)) | (np.count_nonzero(weight, axis=1) < 3)
    h[bad] = np.eye(3)
    u, _, vt = np.linalg.svd(h)
    v, ut = vt.transpose(0, 2, 1), u.transpose(0, 2, 1)
    fix = np.ones((len(h), 3))
    fix[:, 2] = np.sign(np.linalg.det(v @ ut))
    r = v @ (fix[:, :, None] * ut)
    r[bad] = np.nan
    return r, ct - np.einsum("nij,nj->ni", r, cs)


def unwrap_finite(a):
    out = a.copy()
    ok = np.isfinite(a)
    out[ok] = np.unwrap(a[ok])
    return out


def reference_placement(model, coordinates, measured):
    names = [m.name for m in model.markers if m.name in measured]
    n = np.shape(measured[names[0]])[0]
    posed = {k: v for k, v in coordinates.items() if k not in PLACEMENT_COORDINATES}
    at = model_markers(model, posed, n)
    source = np.stack([at[k] for k in names], axis=1)
    target = np.stack([np.asarray(measured[k], float) for k in names], axis=1)
    ok = np.all(np.isfinite(source), axis=2) & np.all(np.isfinite(target), axis=2)
    r, t = reference_kabsch(
        np.where(ok[..., None], source, 0.0), np.where(ok[..., None], target, 0.0), ok * 1.0
    )
    angles = np.full((n, 3), np.nan)
    good = np.all(np.isfinite(r), axis=(1, 2))
    angles[good] = Rotation.from_matrix(r[good]).as_euler("XZY")
    angles = np.stack([unwrap_finite(a) for a in angles.T], axis=1)
    values = np.concatenate([angles, t / 1000.0], axis=1)
    values[~good] = np.nan
    return {c: values[:, i] for i, c in enumerate(PLACEMENT_COORDINATES)}


@cache
def session(hand: str, omit_cmc34: bool, noise_mm: float):
    sim = simulate_session(
        seed=5, hand=hand, omit_cmc34=omit_cmc34, noise_mm=noise_mm, duration_s=1.5
    )
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], pipeline.ProcessOptions())
    task = result.tasks[0]
    table = task.angles
    coordinates = {c: np.radians(table.values[:, table.names.index(c)]) for c in table.mot_columns}
    measured = {markers.display_name(k, result.side): p for k, p in task.markers.items()}
    return session_model(result), coordinates, measured


def assert_same_placement(got, want):
    for c in PLACEMENT_COORDINATES:
        assert np.array_equal(np.isnan(got[c]), np.isnan(want[c])), c
        # Radians and metres: 1e-9 is a nanometre, far below anything written (micrometres).
        np.testing.assert_allclose(got[c], want[c], rtol=0, atol=1e-9, err_msg=c)


@pytest.mark.parametrize(
    ("hand", "omit_cmc34", "noise_mm"),
    [("right", False, 0.0), ("left", False, 0.5), ("right", True, 1.0), ("left", True, 0.0)],
)
def test_the_placement_equals_the_numpy_reference(hand, omit_cmc34, noise_mm):
    model, coordinates, measured = session(hand, omit_cmc34, noise_mm)
    got = placement(model, coordinates, measured)
    assert_same_placement(got, reference_placement(model, coordinates, measured))
    assert np.isfinite(got["thorax_rx"]).all()


def test_missing_markers_and_angles_drop_out_of_the_fit_as_in_the_reference():
    model, coordinates, measured = session("right", False, 0.5)
    n = len(next(iter(measured.values())))
    measured, coordinates = dict(measured), dict(coordinates)
    names = [m.name for m in model.markers if m.name in measured]
    # A few markers missing over a stretch; a finger's angle missing (its markers unposed).
    for k in names[:4]:
        measured[k] = measured[k].copy()
        measured[k][10:40] = np.nan
    coordinates["mcp3_flexion"] = coordinates["mcp3_flexion"].copy()
    coordinates["mcp3_flexion"][20:60] = np.nan
    # Frames with fewer than three usable markers get NaN.
    for k in names[2:]:
        measured[k] = measured[k].copy()
        measured[k][100:105] = np.nan
    got = placement(model, coordinates, measured)
    assert_same_placement(got, reference_placement(model, coordinates, measured))
    assert np.isnan(got["thorax_tx"][100:105]).all()
    assert np.isfinite(np.delete(got["thorax_tx"], np.arange(100, 105))).all()
    assert n > 105


def test_the_fit_recovers_a_known_rigid_motion():
    model, coordinates, _ = session("right", False, 0.0)
    n = len(next(iter(coordinates.values())))
    names = [m.name for m in model.markers]
    posed = model_markers(model, coordinates, n)
    turn = Rotation.from_euler("XZY", [[0.4, -1.1, 2.5]] * n).as_matrix()
    shift = np.array([812.0, -95.5, 1310.25])
    target = np.stack([posed[k] @ turn[0].T + shift for k in names], axis=1)
    rows, values = coordinate_rows(coordinates, n)
    r, t = rigid_fit(joint_table(model, rows, names), values, target)
    np.testing.assert_allclose(r, turn, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t, np.broadcast_to(shift, (n, 3)), rtol=0, atol=1e-9)


def test_a_long_task_fitted_on_two_threads_gives_the_numbers_of_its_halves_fitted_alone():
    model, coordinates, measured = session("right", False, 0.5)
    names = [m.name for m in model.markers if m.name in measured]
    rng = np.random.default_rng(8)
    n = PARALLEL_FRAMES + 1  # split in two, each half below the threshold: one call each
    take = rng.integers(0, len(next(iter(coordinates.values()))), n)
    target = np.stack([measured[k][take] for k in names], axis=1)
    target[rng.random(target.shape[:2]) < 0.05] = np.nan  # missing markers, frames with < 3
    target[17, 2:] = np.nan
    rows, values = coordinate_rows({c: v[take] for c, v in coordinates.items()}, n)
    table = joint_table(model, rows, names)
    r, t = rigid_fit(table, values, target)
    half = n // 2
    parts = [rigid_fit(table, values[:, a:b], target[a:b]) for a, b in ((0, half), (half, n))]
    assert np.isnan(t[17]).all() and np.isfinite(t[18]).all()
    np.testing.assert_array_equal(r, np.concatenate([p[0] for p in parts]))
    np.testing.assert_array_equal(t, np.concatenate([p[1] for p in parts]))


def test_the_xzy_angles_are_scipys_intrinsic_xzy():
    rng = np.random.default_rng(3)
    r = Rotation.random(2000, random_state=rng)
    np.testing.assert_allclose(xzy_angles(r.as_matrix()), r.as_euler("XZY"), rtol=0, atol=1e-9)


def test_markers_given_one_array_each_fit_as_their_table_on_any_number_of_threads(monkeypatch):
    model, coordinates, measured = session("left", True, 0.5)
    names = [m.name for m in model.markers if m.name in measured]
    rng = np.random.default_rng(12)
    n = PARALLEL_FRAMES + 2 * FIT_FRAMES + 77  # shared between threads, a short last range
    take = rng.integers(0, len(next(iter(coordinates.values()))), n)
    table_of = np.stack([measured[k][take] for k in names], axis=1)
    table_of[rng.random(table_of.shape[:2]) < 0.05] = np.nan  # missing markers
    table_of[9, 1, 0] = np.nan  # one coordinate missing: the marker leaves the fit
    table_of[40, :, 1] = np.inf
    # each marker a strided view of a wider table, as the pipeline's markers are
    wide = np.full((n, len(names) + 2, 3), 7.0)
    wide[:, 1:-1] = table_of
    apart = [wide[:, 1 + i] for i in range(len(names))]
    rows, values = coordinate_rows({c: v[take] for c, v in coordinates.items()}, n)
    table = joint_table(model, rows, names)
    monkeypatch.setattr(parallel, "THREADS", 1)
    r, t = rigid_fit(table, values, table_of)
    monkeypatch.setattr(parallel, "THREADS", 4)  # threads even on a one-core machine
    for target in (table_of, apart):
        r2, t2 = rigid_fit(table, values, target)
        np.testing.assert_array_equal(r2, r)
        np.testing.assert_array_equal(t2, t)
    assert np.isnan(t[40]).all() and np.isfinite(t[9]).all()
