"""Joints and reference-compensated angles of the UJI-Hand model.

For a joint between a proximal and a distal segment, the relative transform is
``T = H_prox^-1 @ H_dist`` (paper eq. 1, 11); the reference compensation is
``T_c = T_ref^-1 @ T`` with ``T_ref`` from the reference posture (eq. 12): Ref1 for the
fingers, CMC4, CMC5 and the UJI wrist, Ref2 for the thumb. The rotation of ``T_c`` is
decomposed in the ZXY sequence (:mod:`kinematics.euler`). Only rotations enter the angles,
so the compensated rotation is computed directly as ``(R_prox @ R_ref)^T @ R_dist``.

:func:`hand_angles` does it for every frame in one compiled kernel: it gathers a block of
frames of the markers, builds every segment's axes (:func:`kinematics.frames.block_axes`),
composes every joint's rotation and writes the arguments of the inverse trigonometric
functions, which numpy then evaluates over whole arrays. The kernel gives the same numbers
as the batched numpy products (a test holds it to that); it exists for speed only.

The reference posture of the whole hand (for the OpenSim model) combines the two static
captures: every segment from Ref1, and the thumb chained onto the Ref1 index metacarpal
through the Ref2 transforms of CMC1, MCP1 and IP1.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numba
import numpy as np

from kinematics import angles as dictionary
from kinematics import euler
from kinematics.frames import (
    MARKER_TUPLE,
    ORIGIN_MARKERS,
    SEGMENT_MARKERS,
    SEGMENT_TABLE,
    SEGMENTS,
    ThumbCalibration,
    block_axes,
    calibrate_thumb,
    gather_block,
    homogeneous,
    marker_arrays,
    segment_axes,
    thumb_turns,
)
from kinematics.jit import typed_kernel
from kinematics.parallel import share_frames

#: (joint, proximal segment, distal segment, reference capture) of every hand joint.
JOINTS = dictionary.HAND_JOINTS
THUMB_JOINTS = ("CMC1", "MCP1", "IP1")


def angle_names(joint: str) -> tuple[str, str, str]:
    """Column names of a joint's (F/E, Ab/Ad, axial) angles."""
    if joint == "WRIST":
        return ("uji_wrist_flexion", "uji_wrist_deviation", "uji_wrist_rotation")
    low = joint.lower()
    return (f"{low}_flexion", f"{low}_abduction", f"{low}_rotation")


#: Markers each joint's angles depend on (both segments' frames, aux vectors included).
JOINT_MARKERS: dict[str, tuple[str, ...]] = {
    j: tuple(dict.fromkeys(SEGMENT_MARKERS[p] + SEGMENT_MARKERS[d])) for j, p, d, _ in JOINTS
}


@dataclass(frozen=True)
class HandReference:
    """Everything the reference postures fix for a session (right-hand space).

    Attributes
    ----------
    side : str
        "right" or "left" (left sessions are mirrored into right-hand space).
    ref1_pose, ref2_pose : dict of str to ndarray, shape (3,)
        The static poses, millimetres, mirrored for left hands.
    thumb : ThumbCalibration
    joint_transforms : dict of str to ndarray, shape (4, 4)
        ``T_ref`` of every joint.
    segment_frames : dict of str to ndarray, shape (4, 4)
        Every segment's frame in the combined reference posture (Ref1's lab).
    posture : dict of str to ndarray, shape (3,)
        Every marker in the combined reference posture (thumb markers moved from Ref2).
    """

    side: str
    ref1_pose: dict[str, np.ndarray]
    ref2_pose: dict[str, np.ndarray]
    thumb: ThumbCalibration
    joint_transforms: dict[str, np.ndarray]
    segment_frames: dict[str, np.ndarray]
    posture: dict[str, np.ndarray]


def _frames_of_pose(
    pose: Mapping[str, np.ndarray], thumb: ThumbCalibration
) -> dict[str, np.ndarray]:
    """Every segment's (4, 4) frame in a static pose.

    The thumb frames come from MCP1B turned by psi; in Ref2 that is the plane-normal frame
    itself, since psi is measured there as exactly that turn.
    """
    pts = {n: np.asarray(p, dtype=float)[None, :] for n, p in pose.items()}
    axes = segment_axes(pts, thumb)[0]  # (segment, component, axis)
    return {s: homogeneous(axes[i], pts[ORIGIN_MARKERS[s]][0]) for i, s in enumerate(SEGMENTS)}


def build_reference(
    ref1_pose: Mapping[str, np.ndarray],
    ref2_pose: Mapping[str, np.ndarray],
    *,
    side: str,
    ref2_source: str = "Ref2",
) -> HandReference:
    """Reference transforms of every joint from the two static poses.

    Parameters
    ----------
    ref1_pose, ref2_pose : mapping of str to ndarray, shape (3,)
        Canonical markers of the static poses in right-hand space, millimetres.
    side : str
        Recorded in the result; the poses must already be mirrored for a left hand.
    """
    thumb = calibrate_thumb(ref2_pose, source=ref2_source)
    frames = {
        "Ref1": _frames_of_pose(ref1_pose, thumb),
        "Ref2": _frames_of_pose(ref2_pose, thumb),
    }
    transforms = {j: np.linalg.solve(frames[ref][p], frames[ref][d]) for j, p, d, ref in JOINTS}
    combined = dict(frames["Ref1"])
    for j, p, d, _ in JOINTS:
        if j in THUMB_JOINTS:  # proximal to distal order: CMC1, MCP1, IP1
            combined[d] = combined[p] @ transforms[j]
    # Rigid move of the Ref2 thumb onto the Ref1 index metacarpal.
    move = combined["metacarpal2"] @ np.linalg.inv(frames["Ref2"]["metacarpal2"])
    thumb_markers = ("CMC1", "MCP1A", "MCP1B", "IP1", "FT1")
    posture = {n: np.asarray(p, dtype=float) for n, p in ref1_pose.items()}
    for n in thumb_markers:
        posture[n] = move[:3, :3] @ ref2_pose[n] + move[:3, 3]
    return HandReference(
        side=side,
        ref1_pose={n: np.asarray(p, dtype=float) for n, p in ref1_pose.items()},
        ref2_pose={n: np.asarray(p, dtype=float) for n, p in ref2_pose.items()},
        thumb=thumb,
        joint_transforms=transforms,
        segment_frames=combined,
        posture=posture,
    )


@dataclass(frozen=True)
class HandAngles:
    """Angles of one capture.

    Attributes
    ----------
    values : dict of str to ndarray, shape (n_frames,)
        Degrees, every name of :func:`angle_names` for every joint.
    singular : dict of str to ndarray of bool, shape (n_frames,)
        Per joint, frames where the ZXY sequence was singular (axial set to 0).
    """

    values: dict[str, np.ndarray]
    singular: dict[str, np.ndarray]


#: Frames per block inside the kernel: a block's markers and segment axes stay in the CPU
#: caches.
BLOCK_FRAMES = 512
#: Frames per call of the inverse trigonometric functions on the kernel's output, and per
#: range of frames a thread takes (:func:`kinematics.parallel.share_frames`).
TRIG_FRAMES = 4096
#: Frames from which :func:`hand_angles` shares its ranges between threads (below it,
#: waking a thread costs about what it saves).
PARALLEL_FRAMES = 2 * TRIG_FRAMES

#: (proximal, distal) segment indices of every joint, in JOINTS order.
_JOINT_SEGMENTS = np.array([(SEGMENTS.index(p), SEGMENTS.index(d)) for _, p, d, _ in JOINTS])


def hand_angles(
    points: Mapping[str, np.ndarray],
    reference: HandReference,
    *,
    mirror: bool = False,
    out: np.ndarray | None = None,
) -> HandAngles:
    """Reference-compensated ZXY angles of every hand joint.

    Parameters
    ----------
    points : mapping of str to ndarray, shape (n_frames, 3)
        Canonical markers, millimetres (NaN where missing), in right-hand space or, with
        ``mirror``, of a left hand still in the lab (mirrored on the fly, as
        :func:`kinematics.frames.mirror` does).
    reference : HandReference
    out : ndarray, shape (n_joints, 3, n_frames), optional
        Where to write the angles (joints in :data:`JOINTS` order, then F/E, Ab/Ad, axial);
        the returned values are views of it.
    """
    markers = marker_arrays(points)
    n = len(markers[0])
    r_ref = np.stack([reference.joint_transforms[j][:3, :3] for j, _, _, _ in JOINTS])
    turns = thumb_turns(reference.thumb)
    flip_y = -1.0 if mirror else 1.0
    if out is None:
        out = np.empty((len(JOINTS), 3, n))
    singular = np.empty((len(JOINTS), n), dtype=bool)

    def work(ranges: Iterator[tuple[int, int]]) -> None:
        args = np.empty((5, len(JOINTS), min(n, TRIG_FRAMES)))
        for start, stop in ranges:
            a = args[:, :, : stop - start]
            _zxy_arguments(
                markers,
                flip_y,
                start,
                SEGMENT_TABLE,
                turns,
                _JOINT_SEGMENTS,
                r_ref,
                BLOCK_FRAMES,
                euler.GIMBAL_TOLERANCE**2,
                a,
                singular[:, start:stop],
            )
            angles = out[:, :, start:stop]
            np.arctan2(a[3], a[4], out=angles[:, 0])  # gamma
            np.arcsin(a[0], out=angles[:, 1])  # alpha
            np.arctan2(a[1], a[2], out=angles[:, 2])  # beta
            np.degrees(angles, out=angles)

    # Every frame's angles depend on that frame alone: from PARALLEL_FRAMES frames on, the
    # ranges are shared between threads (the kernel and the ufuncs release the GIL).
    share_frames(n, TRIG_FRAMES, work, threads=None if n >= PARALLEL_FRAMES else 1)
    values: dict[str, np.ndarray] = {}
    flags: dict[str, np.ndarray] = {}
    for i, (j, _, _, _) in enumerate(JOINTS):
        fe, ab, ax = angle_names(j)
        values[fe], values[ab], values[ax] = out[i, 0], out[i, 1], out[i, 2]
        flags[j] = singular[i]
    return HandAngles(values=values, singular=flags)


@typed_kernel(
    numba.void(
        MARKER_TUPLE,
        numba.float64,
        numba.int64,
        numba.int64[:, ::1],
        numba.float64[:, ::1],
        numba.int64[:, ::1],
        numba.float64[:, :, ::1],
        numba.int64,
        numba.float64,
        numba.float64[:, :, :],
        numba.bool_[:, :],
    )
)
def _zxy_arguments(markers, flip_y, first, table, turns, joints, r_ref, block, tol2, out, singular):  # type: ignore[no-untyped-def]
    """Arguments of the inverse trigonometric functions giving every joint's ZXY angles.

    For frames ``first:first + n``, into ``out`` (5, n_joints, n), ``block`` frames at a
    time: ``alpha = asin(out[0])``, ``beta = atan2(out[1], out[2])``, ``gamma =
    atan2(out[3], out[4])``, the decomposition of :func:`kinematics.euler.decompose_zxy`
    (singular frames flagged in ``singular``, given beta = atan2(0, 1) = 0 and the whole
    Z-Y turn to gamma). The compensated rotation is ``(R_prox @ R_ref)^T @ R_dist``: entry
    (i, k) is column i of ``R_prox @ R_ref`` dotted with axis k of the distal segment.
    """
    n = out.shape[2]
    q = np.empty((len(markers), 3, block))
    r = np.empty((table.shape[0], 3, 3, block))
    for start in range(0, n, block):
        count = min(block, n - start)
        gather_block(markers, flip_y, first + start, count, q)
        block_axes(q, count, table, turns, r)
        for j in range(joints.shape[0]):
            p, d = joints[j, 0], joints[j, 1]
            # R_ref entries as scalars: the compiler cannot tell that the stores to out leave
            # r_ref alone, so loads through the array would be repeated every frame.
            f00, f01, f02 = r_ref[j, 0, 0], r_ref[j, 0, 1], r_ref[j, 0, 2]
            f10, f11, f12 = r_ref[j, 1, 0], r_ref[j, 1, 1], r_ref[j, 1, 2]
            f20, f21, f22 = r_ref[j, 2, 0], r_ref[j, 2, 1], r_ref[j, 2, 2]
            for i in range(count):
                # aci: component c of column i of R_prox @ R_ref
                px0, px1, px2 = r[p, 0, 0, i], r[p, 1, 0, i], r[p, 2, 0, i]
                py0, py1, py2 = r[p, 0, 1, i], r[p, 1, 1, i], r[p, 2, 1, i]
                pz0, pz1, pz2 = r[p, 0, 2, i], r[p, 1, 2, i], r[p, 2, 2, i]
                a00 = px0 * f00 + py0 * f10 + pz0 * f20
                a10 = px1 * f00 + py1 * f10 + pz1 * f20
                a20 = px2 * f00 + py2 * f10 + pz2 * f20
                a01 = px0 * f01 + py0 * f11 + pz0 * f21
                a11 = px1 * f01 + py1 * f11 + pz1 * f21
                a21 = px2 * f01 + py2 * f11 + pz2 * f21
                a02 = px0 * f02 + py0 * f12 + pz0 * f22
                a12 = px1 * f02 + py1 * f12 + pz1 * f22
                a22 = px2 * f02 + py2 * f12 + pz2 * f22
                dx0, dx1, dx2 = r[d, 0, 0, i], r[d, 1, 0, i], r[d, 2, 0, i]
                dy0, dy1, dy2 = r[d, 0, 1, i], r[d, 1, 1, i], r[d, 2, 1, i]
                dz0, dz1, dz2 = r[d, 0, 2, i], r[d, 1, 2, i], r[d, 2, 2, i]
                t = start + i
                r00 = a00 * dx0 + a10 * dx1 + a20 * dx2
                r10 = a01 * dx0 + a11 * dx1 + a21 * dx2
                r01 = a00 * dy0 + a10 * dy1 + a20 * dy2
                r11 = a01 * dy0 + a11 * dy1 + a21 * dy2
                r20 = a02 * dx0 + a12 * dx1 + a22 * dx2
                r21 = a02 * dy0 + a12 * dy1 + a22 * dy2
                r22 = a02 * dz0 + a12 * dz1 + a22 * dz2
                # clip to [-1, 1] (rounding can step past it); NaN stays NaN
                out[0, j, t] = 1.0 if r21 > 1.0 else (-1.0 if r21 < -1.0 else r21)
                sing = r20 * r20 + r22 * r22 < tol2
                singular[j, t] = sing
                out[1, j, t] = 0.0 if sing else -r20
                out[2, j, t] = 1.0 if sing else r22
                out[3, j, t] = r10 if sing else -r01
                out[4, j, t] = r00 if sing else r11
