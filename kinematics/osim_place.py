"""Where the OpenSim model stands in the lab: its forward kinematics and the thorax placement.

The model's arm is not measured (its lengths are body proportions, its angles Vicon's), so
the thorax cannot be put where the subject's was. Instead ``ground_thorax`` is a free joint
(:data:`kinematics.io.osim_model.PLACEMENT_COORDINATES`) whose six coordinates the ``.mot``
carries, computed here frame by frame:

1. the model is posed with the frame's ``.mot`` angles and the thorax at the lab origin, by
   the same kinematics OpenSim applies (:func:`body_transforms`);
2. the rigid motion that lays the posed model markers on the measured markers, least
   squares over every marker present in the frame (Kabsch), is the thorax placement;
3. it is written as the X-Z-Y body-fixed rotation angles (unwrapped over time, so that the
   coordinates are continuous) and the translation in metres.

So, played in OpenSim, the model markers lie on the ``.trc`` markers in the lab frame, as
closely as the angles reproduce the hand: exactly for markers that follow the model, and the
least-squares compromise otherwise (an axial rotation the model has no coordinate for, noise).
A marker enters a frame's fit when it is measured and its body is posed (no missing angle on
the way from the thorax); a frame with fewer than three such markers gets NaN.

Two statements of the computation: :func:`body_transforms` and :func:`model_markers` in
array code (4x4 products per joint over all frames; the reference, clear and slow), and the
compiled kernel of :mod:`kinematics.osim_kernel` (poses, markers and the fit, frame by
frame), which :func:`placement` uses. A test holds the placement to one computed from
:func:`model_markers` with an SVD (Kabsch) fit and scipy's Euler angles.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from kinematics.errors import KinematicsInputError
from kinematics.io.osim_model import PLACEMENT_COORDINATES
from kinematics.io.osim_parts import Axis, Frame, Joint, OsimModel
from kinematics.osim_kernel import coordinate_rows, joint_order, joint_table, rigid_fit

__all__ = ["PLACEMENT_COORDINATES", "body_transforms", "model_markers", "placement", "xzy_angles"]


def _transform(frame: Frame) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = frame.rotation, frame.translation
    return out


def _about(axis: Axis, q: np.ndarray) -> np.ndarray:
    """(n, 4, 4) rotations by ``q`` (n,) radians about the unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis.axis, float)
    k = k / np.linalg.norm(k)
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    out = np.tile(np.eye(4), (q.shape[0], 1, 1))
    out[:, :3, :3] = np.eye(3) + s * cross + (1.0 - c) * (cross @ cross)
    return out


def body_transforms(
    model: OsimModel, coordinates: Mapping[str, np.ndarray], n_frames: int
) -> dict[str, np.ndarray]:
    """Every body's transform in ground, ``(n_frames, 4, 4)``, metres.

    Parameters
    ----------
    model : OsimModel
    coordinates : mapping of str to ndarray, shape (n_frames,)
        Radians (rotations) and metres (translations); a coordinate not given is 0.
    n_frames : int
    """
    zero = np.zeros(n_frames)
    poses: dict[str, np.ndarray] = {"ground": np.tile(np.eye(4), (n_frames, 1, 1))}
    for joint in joint_order(model):
        poses[joint.child] = _child_pose(joint, poses[joint.parent], coordinates, zero)
    del poses["ground"]
    return poses


def _child_pose(
    joint: Joint, parent: np.ndarray, coordinates: Mapping[str, np.ndarray], zero: np.ndarray
) -> np.ndarray:
    """The child's transforms (n, 4, 4) from the parent's, as OpenSim's CustomJoint."""
    n_frames = zero.shape[0]
    pose = parent @ _transform(joint.parent_offset)
    if joint.translations:
        shift = np.tile(np.eye(4), (n_frames, 1, 1))
        shift[:, :3, 3] = sum(
            np.asarray(coordinates.get(a.coordinate, zero), float)[:, None] * a.axis
            for a in joint.translations
        )
        pose = pose @ shift
    for a in joint.rotations:
        if a.coordinate:
            pose = pose @ _about(a, np.asarray(coordinates.get(a.coordinate, zero), float))
    if joint.child_offset is not None:
        pose = pose @ np.linalg.inv(_transform(joint.child_offset))
    return pose


def model_markers(
    model: OsimModel, coordinates: Mapping[str, np.ndarray], n_frames: int
) -> dict[str, np.ndarray]:
    """Model markers in ground, ``(n_frames, 3)`` each, millimetres, by marker name."""
    poses = body_transforms(model, coordinates, n_frames)
    return {
        m.name: (poses[m.body][:, :3, :3] @ m.location + poses[m.body][:, :3, 3]) * 1000.0
        for m in model.markers
    }


def xzy_angles(r: np.ndarray) -> np.ndarray:
    """Body-fixed X-Z-Y angles (n, 3), radians, of rotations ``r`` (n, 3, 3).

    ``r = Rx(a) Rz(b) Ry(c)`` with a and c in (-pi, pi], b in [-pi/2, pi/2]: then
    ``r[0, 1] = -sin b``, ``r[2, 1] / r[1, 1] = tan a`` and ``r[0, 2] / r[0, 0] = tan c``
    (cos b > 0). At b = ±90° (the thorax on its side, which no capture gives) a and c are
    not separated; the formulas then return some split of their sum.
    """
    a = np.arctan2(r[:, 2, 1], r[:, 1, 1])
    b = np.arcsin(np.clip(-r[:, 0, 1], -1.0, 1.0))
    c = np.arctan2(r[:, 0, 2], r[:, 0, 0])
    return np.stack([a, b, c], axis=1)


def _unwrap(angles: np.ndarray) -> np.ndarray:
    """np.unwrap along time over the finite samples only (NaN stays NaN)."""
    out = angles.copy()
    ok = np.isfinite(angles)
    out[ok] = np.unwrap(angles[ok])
    return out


def placement(
    model: OsimModel,
    coordinates: Mapping[str, np.ndarray],
    measured: Mapping[str, np.ndarray],
) -> dict[str, np.ndarray]:
    """The ``ground_thorax`` coordinates that lay the model's markers on ``measured``.

    Parameters
    ----------
    model : OsimModel
    coordinates : mapping of str to ndarray, shape (n_frames,)
        The other coordinates, radians; the placement coordinates given here are ignored.
    measured : mapping of str to ndarray, shape (n_frames, 3)
        Measured markers in the lab, millimetres, by the model's marker names; NaN where
        missing. Markers the model lacks are ignored.

    Returns
    -------
    dict of str to ndarray, shape (n_frames,)
        :data:`PLACEMENT_COORDINATES`: three angles in radians, three translations in metres.
    """
    names = [m.name for m in model.markers if m.name in measured]
    if len(names) < 3:
        raise KinematicsInputError(
            f"model {model.name}: expected at least 3 of its markers among the measured ones, "
            f"found {len(names)}"
        )
    n = np.shape(measured[names[0]])[0]
    posed = {k: v for k, v in coordinates.items() if k not in PLACEMENT_COORDINATES}
    rows, values = coordinate_rows(posed, n)
    table = joint_table(model, rows, names)
    arrays = [np.asarray(measured[k], dtype=np.float64) for k in names]
    for k, a in zip(names, arrays, strict=True):
        if a.shape != (n, 3):
            raise KinematicsInputError(
                f"model {model.name}: marker {k} has shape {a.shape}, expected ({n}, 3)"
            )
    r, t = rigid_fit(table, values, arrays)
    good = np.all(np.isfinite(r), axis=(1, 2))
    angles = np.full((n, 3), np.nan)
    angles[good] = xzy_angles(r[good])
    angles = np.stack([_unwrap(a) for a in angles.T], axis=1)
    out = np.concatenate([angles, t / 1000.0], axis=1)
    out[~good] = np.nan
    return {c: out[:, i] for i, c in enumerate(PLACEMENT_COORDINATES)}
