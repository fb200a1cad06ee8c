"""The model's forward kinematics and the sums of its placement fit, as one compiled kernel.

:func:`kinematics.osim_place.body_transforms` states the kinematics OpenSim applies in array
code: one batch of 4x4 products per joint. That is clear but slow for a long task (a few
hundred array passes over every frame), so :func:`rigid_fit` runs the same products
frame by frame in a kernel, keeps every pose in a few registers' worth of scratch, and
returns the least-squares rigid fit of each frame (:func:`rigid_fit`).

The model is first flattened into a :class:`JointTable` (the joints in the order
``body_transforms`` poses them, parents first). A pose is kept as a 3x4 matrix ``[R | t]``
(the last row of a rigid transform is always ``0 0 0 1``); each joint applies, in OpenSim's
order, its parent offset, its translations, its rotations (Rodrigues' formula, the same as
``body_transforms``) and the inverse of its child offset. A missing (NaN) coordinate makes
the poses below it NaN, so their markers drop out of the fit, as in the array code.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import partial

import numba
import numpy as np

from kinematics.errors import KinematicsInputError
from kinematics.gaps import stack_markers
from kinematics.horn import best_rotation
from kinematics.io.osim_parts import Frame, Joint, OsimModel
from kinematics.jit import kernel, typed_kernel
from kinematics.parallel import share_frames

#: At most this many translation and rotation axes per joint (OpenSim's CustomJoint).
AXES_PER_JOINT = 3
#: Frames from which :func:`rigid_fit` shares the fit between threads (a minute at 100 Hz:
#: below it, waking the threads costs more than they save).
PARALLEL_FRAMES = 6000
#: Frames per range a thread takes (:func:`kinematics.parallel.share_frames`): a few
#: milliseconds of work, so that threads that other work slows down still finish together.
FIT_FRAMES = 1024


@dataclass(frozen=True)
class JointTable:
    """A model's joints as arrays, parents before children.

    Attributes
    ----------
    parent : ndarray of int64, shape (n_joints,)
        Row of the joint whose child is this joint's parent; -1 for ground.
    offset, child_inverse : ndarray, shape (n_joints, 3, 4)
        Parent offset frame and inverse child offset frame (identity when there is none),
        ``[R | t]``, metres.
    has_child : ndarray of bool, shape (n_joints,)
        Whether the joint has a child offset frame (else it is not applied).
    translation_coordinate, rotation_coordinate : ndarray of int64, shape (n_joints, 3)
        Row of each axis's coordinate in the kernel's coordinate array; -1 for an axis with
        no coordinate or whose coordinate is not given (0: no motion).
    translation_axis, rotation_axis : ndarray, shape (n_joints, 3, 3)
        The axes, unit vectors for the rotations.
    marker_joint : ndarray of int64, shape (n_markers,)
        Row of the joint that poses each marker's body.
    marker_location : ndarray, shape (n_markers, 3)
        Each marker in its body's frame, metres.
    """

    parent: np.ndarray
    offset: np.ndarray
    child_inverse: np.ndarray
    has_child: np.ndarray
    translation_coordinate: np.ndarray
    translation_axis: np.ndarray
    rotation_coordinate: np.ndarray
    rotation_axis: np.ndarray
    marker_joint: np.ndarray
    marker_location: np.ndarray


def joint_order(model: OsimModel) -> list[Joint]:
    """The model's joints, each after the joint that poses its parent body.

    Raises KinematicsInputError naming the joints that do not hang from ground.
    """
    posed = {"ground"}
    order: list[Joint] = []
    pending = list(model.joints)
    while pending:
        ready = [j for j in pending if j.parent in posed]
        if not ready:
            raise KinematicsInputError(
                f"model {model.name}: joints {', '.join(j.name for j in pending)} do not "
                "hang from ground"
            )
        order += ready
        posed.update(j.child for j in ready)
        pending = [j for j in pending if j not in ready]
    return order


def _matrix34(frame: Frame | None, *, inverse: bool = False) -> np.ndarray:
    out = np.zeros((3, 4))
    if frame is None:
        out[:, :3] = np.eye(3)
        return out
    full: np.ndarray = np.eye(4)
    full[:3, :3], full[:3, 3] = frame.rotation, frame.translation
    if inverse:
        full = np.linalg.inv(full)  # as body_transforms does, for the same numbers
    return np.ascontiguousarray(full[:3])


def joint_table(model: OsimModel, coordinates: Sequence[str], markers: Sequence[str]) -> JointTable:
    """Flatten ``model`` for :func:`rigid_fit`.

    ``coordinates`` names the rows of the kernel's coordinate array; ``markers`` the model
    markers to pose, in the order of the kernel's marker axis. Raises KinematicsInputError
    when a joint does not hang from ground (as ``body_transforms`` does).
    """
    order = joint_order(model)
    row = {j.child: i for i, j in enumerate(order)}
    column = {c: i for i, c in enumerate(coordinates)}
    n = len(order)
    parent = np.array([row.get(j.parent, -1) for j in order], dtype=np.int64)
    t_coord = np.full((n, AXES_PER_JOINT), -1, dtype=np.int64)
    r_coord = np.full((n, AXES_PER_JOINT), -1, dtype=np.int64)
    t_axis = np.zeros((n, AXES_PER_JOINT, 3))
    r_axis = np.zeros((n, AXES_PER_JOINT, 3))
    for i, joint in enumerate(order):
        for k, a in enumerate(joint.translations):
            t_coord[i, k] = column.get(a.coordinate, -1)
            t_axis[i, k] = a.axis
        for k, a in enumerate(joint.rotations):
            axis = np.asarray(a.axis, float)
            r_coord[i, k] = column.get(a.coordinate, -1) if a.coordinate else -1
            r_axis[i, k] = axis / np.linalg.norm(axis)
    by_name = {m.name: m for m in model.markers}
    chosen = [by_name[m] for m in markers]
    return JointTable(
        parent=parent,
        offset=np.stack([_matrix34(j.parent_offset) for j in order]),
        child_inverse=np.stack([_matrix34(j.child_offset, inverse=True) for j in order]),
        has_child=np.array([j.child_offset is not None for j in order]),
        translation_coordinate=t_coord,
        translation_axis=t_axis,
        rotation_coordinate=r_coord,
        rotation_axis=r_axis,
        marker_joint=np.array([row[m.body] for m in chosen], dtype=np.int64),
        marker_location=np.array([m.location for m in chosen], dtype=np.float64).reshape(-1, 3),
    )


@kernel
def _compose(a, b, out):  # type: ignore[no-untyped-def]
    # out = a . b for 3x4 rigid transforms [R | t] (out may not alias a or b).
    for i in range(3):
        for j in range(4):
            s = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
            out[i, j] = s + a[i, 3] if j == 3 else s


@kernel
def _rotate(pose, axis, q, tmp):  # type: ignore[no-untyped-def]
    # pose <- pose . Rot(axis, q), with Rot = I + sin(q) K + (1 - cos(q)) K^2 (K = [axis]x).
    s, c1 = np.sin(q), 1.0 - np.cos(q)
    x, y, z = axis[0], axis[1], axis[2]
    # K^2 = a a^T - I for a unit axis; written out as body_transforms' K @ K is.
    m00, m01, m02 = 1.0 + c1 * (-(z * z) - y * y), -s * z + c1 * (y * x), s * y + c1 * (z * x)
    m10, m11, m12 = s * z + c1 * (x * y), 1.0 + c1 * (-(z * z) - x * x), -s * x + c1 * (z * y)
    m20, m21, m22 = -s * y + c1 * (x * z), s * x + c1 * (y * z), 1.0 + c1 * (-(y * y) - x * x)
    for i in range(3):
        p0, p1, p2 = pose[i, 0], pose[i, 1], pose[i, 2]
        tmp[i, 0] = p0 * m00 + p1 * m10 + p2 * m20
        tmp[i, 1] = p0 * m01 + p1 * m11 + p2 * m21
        tmp[i, 2] = p0 * m02 + p1 * m12 + p2 * m22
    for i in range(3):
        for j in range(3):
            pose[i, j] = tmp[i, j]


@kernel
def _pose_frame(  # type: ignore[no-untyped-def]
    f, parent, offset, child_inv, has_child, t_coord, t_axis, r_coord, r_axis, coords, poses, tmp
):
    # Every joint's child pose at frame f into poses (n_joints, 3, 4).
    for j in range(parent.shape[0]):
        p = parent[j]
        pose = poses[j]
        if p < 0:
            for i in range(3):
                for k in range(4):
                    pose[i, k] = offset[j, i, k]
        else:
            _compose(poses[p], offset[j], pose)
        moved = False
        d0 = d1 = d2 = 0.0
        for k in range(t_coord.shape[1]):
            c = t_coord[j, k]
            if c >= 0:
                v = coords[c, f]
                d0 += v * t_axis[j, k, 0]
                d1 += v * t_axis[j, k, 1]
                d2 += v * t_axis[j, k, 2]
                moved = True
        if moved:
            for i in range(3):
                pose[i, 3] += pose[i, 0] * d0 + pose[i, 1] * d1 + pose[i, 2] * d2
        for k in range(r_coord.shape[1]):
            c = r_coord[j, k]
            if c >= 0:
                _rotate(pose, r_axis[j, k], coords[c, f], tmp)
        if has_child[j]:
            _compose(pose, child_inv[j], tmp)
            for i in range(3):
                for k in range(4):
                    pose[i, k] = tmp[i, k]


_I1, _I2, _F2, _F3 = (
    numba.int64[::1],
    numba.int64[:, ::1],
    numba.float64[:, ::1],
    numba.float64[:, :, ::1],
)


# Typed, so loaded with the library (while the command line parses its inputs) rather than
# at the first fit, when the writers wait for it. rigid_fit passes arrays of these layouts.
@typed_kernel(
    numba.void(
        _I1, _F3, _F3, numba.bool_[::1], _I2, _F3, _I2, _F3, _I1, _F2, _F2, _F3, numba.int64,
        _F3, _F2, numba.int64, numba.int64,
    )
)  # fmt: skip
def _fit_frames(  # type: ignore[no-untyped-def]
    parent,
    offset,
    child_inv,
    has_child,
    t_coord,
    t_axis,
    r_coord,
    r_axis,
    m_joint,
    m_loc,
    coords,
    target,
    target_first,
    rot,
    shift,
    first,
    stop,
):
    # Frames first to stop - 1 only: a frame's fit depends on no other frame. Frame f's
    # measured markers are target[f - target_first].
    k = m_loc.shape[0]
    poses = np.empty((parent.shape[0], 3, 4))
    tmp = np.empty((3, 4))
    src = np.empty((k, 3))
    ok = np.empty(k, dtype=np.bool_)
    h = np.empty((3, 3))
    q = np.empty(4)
    a4 = np.empty((4, 4))
    v4 = np.empty((4, 4))
    for f in range(first, stop):
        tg = target[f - target_first]
        _pose_frame(
            f, parent, offset, child_inv, has_child, t_coord, t_axis, r_coord, r_axis, coords,
            poses, tmp,
        )  # fmt: skip
        m = 0
        cs0 = cs1 = cs2 = ct0 = ct1 = ct2 = 0.0
        for i in range(k):
            pose = poses[m_joint[i]]
            lx, ly, lz = m_loc[i, 0], m_loc[i, 1], m_loc[i, 2]
            good = True
            for c in range(3):
                x = pose[c, 0] * lx + pose[c, 1] * ly + pose[c, 2] * lz + pose[c, 3]
                src[i, c] = x * 1000.0
                if not (np.isfinite(src[i, c]) and np.isfinite(tg[i, c])):
                    good = False
            ok[i] = good
            if good:
                m += 1
                cs0, cs1, cs2 = cs0 + src[i, 0], cs1 + src[i, 1], cs2 + src[i, 2]
                ct0, ct1, ct2 = ct0 + tg[i, 0], ct1 + tg[i, 1], ct2 + tg[i, 2]
        if m < 3:
            for c in range(3):
                shift[f, c] = np.nan
                for d in range(3):
                    rot[f, c, d] = np.nan
            continue
        cs0, cs1, cs2 = cs0 / m, cs1 / m, cs2 / m
        ct0, ct1, ct2 = ct0 / m, ct1 / m, ct2 / m
        for c in range(3):
            for d in range(3):
                h[c, d] = 0.0
        for i in range(k):
            if ok[i]:
                u0, u1, u2 = src[i, 0] - cs0, src[i, 1] - cs1, src[i, 2] - cs2
                w0, w1, w2 = tg[i, 0] - ct0, tg[i, 1] - ct1, tg[i, 2] - ct2
                h[0, 0] += u0 * w0
                h[0, 1] += u0 * w1
                h[0, 2] += u0 * w2
                h[1, 0] += u1 * w0
                h[1, 1] += u1 * w1
                h[1, 2] += u1 * w2
                h[2, 0] += u2 * w0
                h[2, 1] += u2 * w1
                h[2, 2] += u2 * w2
        best_rotation(h, q, a4, v4)
        w, x, y, z = q[0], q[1], q[2], q[3]
        r = rot[f]
        r[0, 0], r[0, 1], r[0, 2] = (
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
        )
        r[1, 0], r[1, 1], r[1, 2] = (
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
        )
        r[2, 0], r[2, 1], r[2, 2] = (
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        )
        shift[f, 0] = ct0 - (r[0, 0] * cs0 + r[0, 1] * cs1 + r[0, 2] * cs2)
        shift[f, 1] = ct1 - (r[1, 0] * cs0 + r[1, 1] * cs1 + r[1, 2] * cs2)
        shift[f, 2] = ct2 - (r[2, 0] * cs0 + r[2, 1] * cs1 + r[2, 2] * cs2)


def rigid_fit(
    table: JointTable, coordinates: np.ndarray, target: np.ndarray | Sequence[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the rigid motion that lays the posed model markers on the measured ones.

    Least squares over the markers both posed and measured in the frame (Horn's quaternion
    solution, the same optimum as Kabsch's SVD with the reflection excluded).

    Parameters
    ----------
    table : JointTable
    coordinates : ndarray, shape (n_coordinates, n_frames)
        Rows as named to :func:`joint_table`: radians or metres.
    target : ndarray, shape (n_frames, n_markers, 3), or sequence of ndarray, shape (n_frames, 3)
        Measured markers, millimetres, NaN where missing; markers in ``table``'s order.
        Given one array per marker, each range of frames is gathered where it is fitted
        (no table of all the markers is built).

    Returns
    -------
    rotation : ndarray, shape (n_frames, 3, 3)
    translation : ndarray, shape (n_frames, 3)
        Millimetres: ``measured ≈ rotation @ posed + translation``. NaN in a frame with
        fewer than three markers in the fit.
    """
    stacked = isinstance(target, np.ndarray)
    n = target.shape[0] if isinstance(target, np.ndarray) else len(target[0])
    rot, shift = np.empty((n, 3, 3)), np.empty((n, 3))
    fit = partial(
        _fit_frames,
        table.parent,
        table.offset,
        table.child_inverse,
        table.has_child,
        table.translation_coordinate,
        table.translation_axis,
        table.rotation_coordinate,
        table.rotation_axis,
        table.marker_joint,
        table.marker_location,
        np.require(coordinates, np.float64, ["C", "W"]),
    )
    whole = np.require(target, np.float64, ["C", "W"]) if stacked else None
    markers = [] if stacked else [np.asarray(m, dtype=np.float64) for m in target]

    def work(ranges: Iterator[tuple[int, int]]) -> None:
        for start, stop in ranges:
            if whole is not None:
                fit(whole, 0, rot, shift, start, stop)
            else:
                # Frame by frame in one compiled pass. A sample with a coordinate missing
                # becomes missing in all three, which changes no fit: the fit leaves out a
                # marker with any coordinate not finite.
                part, _ = stack_markers([m[start:stop] for m in markers])
                fit(part, start, rot, shift, start, stop)

    # The longest step of writing a task: its frames in ranges that threads take in turn
    # (the kernel releases the GIL; each call writes only its own frames' rows), the same
    # numbers as in one call.
    share_frames(n, FIT_FRAMES, work, threads=None if n >= PARALLEL_FRAMES else 1)
    return rot, shift


def coordinate_rows(
    coordinates: Mapping[str, np.ndarray], n_frames: int
) -> tuple[list[str], np.ndarray]:
    """Names and (n_coordinates, n_frames) values of ``coordinates``, for the kernel."""
    names = list(coordinates)
    values = np.empty((len(names), n_frames))
    for i, c in enumerate(names):
        values[i] = coordinates[c]
    return names, values
