"""Joints and reference-compensated angles of the UJI-Hand model.

For a joint between a proximal and a distal segment, the relative transform is
``T = H_prox^-1 @ H_dist`` (paper eq. 1, 11); the reference compensation is
``T_c = T_ref^-1 @ T`` with ``T_ref`` from the reference posture (eq. 12): Ref1 for the
fingers, CMC4, CMC5 and the UJI wrist, Ref2 for the thumb. The rotation of ``T_c`` is
decomposed in the ZXY sequence (:mod:`kinematics.euler`). Only rotations enter the angles,
so the compensated rotation is computed directly as ``(R_prox @ R_ref)^T @ R_dist``.

The reference posture of the whole hand (for the OpenSim model) combines the two static
captures: every segment from Ref1, and the thumb chained onto the Ref1 index metacarpal
through the Ref2 transforms of CMC1, MCP1 and IP1.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from kinematics import angles as dictionary
from kinematics import euler
from kinematics.frames import (
    ORIGIN_MARKERS,
    SEGMENT_MARKERS,
    SEGMENTS,
    ThumbCalibration,
    calibrate_thumb,
    homogeneous,
    segment_axes,
)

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
    axes = segment_axes(pts, thumb)[..., 0]  # (axis, component, segment)
    return {
        s: homogeneous(axes[:, :, i].T, pts[ORIGIN_MARKERS[s]][0]) for i, s in enumerate(SEGMENTS)
    }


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


#: Frames per block: the kernel's temporaries for one block stay in the CPU caches, which
#: is several times faster than streaming whole-trial temporaries through memory.
BLOCK_FRAMES = 1024


def hand_angles(points: Mapping[str, np.ndarray], reference: HandReference) -> HandAngles:
    """Reference-compensated ZXY angles of every hand joint.

    Parameters
    ----------
    points : mapping of str to ndarray, shape (n_frames, 3)
        Canonical markers in right-hand space, millimetres (NaN where missing).
    reference : HandReference
    """
    n = len(next(iter(points.values())))
    out = np.empty((3, len(JOINTS), n))
    singular = np.zeros((len(JOINTS), n), dtype=bool)
    r_ref = np.stack([reference.joint_transforms[j][:3, :3] for j, _, _, _ in JOINTS])
    for start in range(0, n, BLOCK_FRAMES):  # blocks of frames, vectorised within
        block = slice(start, start + BLOCK_FRAMES)
        _angles_block(
            {m: p[block] for m, p in points.items()},
            reference.thumb,
            r_ref,
            out[:, :, block],
            singular[:, block],
        )
    np.degrees(out, out=out)
    values: dict[str, np.ndarray] = {}
    flags: dict[str, np.ndarray] = {}
    for i, (j, _, _, _) in enumerate(JOINTS):
        fe, ab, ax = angle_names(j)
        values[fe], values[ab], values[ax] = out[0, i], out[1, i], out[2, i]
        flags[j] = singular[i]
    return HandAngles(values=values, singular=flags)


_P_IDX = np.array([SEGMENTS.index(p) for _, p, _, _ in JOINTS])
_D_IDX = np.array([SEGMENTS.index(d) for _, _, d, _ in JOINTS])


def _angles_block(
    points: Mapping[str, np.ndarray],
    thumb: ThumbCalibration,
    r_ref: np.ndarray,
    out: np.ndarray,
    singular: np.ndarray,
) -> None:
    """Radians (gamma, alpha, beta) of every joint for one block, written into ``out``."""
    axes = segment_axes(points, thumb)  # (3 axes, 3 components, S, n)
    ap = axes[:, :, _P_IDX]  # (3, 3, J, n)
    ad = axes[:, :, _D_IDX]
    # Column i of A = R_prox @ R_ref, as (3 components, J, n): A[:, i] = sum_l R_ref[l, i] axis_l.
    cols = [
        r_ref[:, 0, i, None] * ap[0] + r_ref[:, 1, i, None] * ap[1] + r_ref[:, 2, i, None] * ap[2]
        for i in range(3)
    ]

    def rc(i: int, k: int) -> np.ndarray:
        # Entry (i, k) of the compensated rotation A^T @ R_dist: column i of A . axis k.
        a, d = cols[i], ad[k]
        return a[0] * d[0] + a[1] * d[1] + a[2] * d[2]

    gamma, alpha, beta, sing = euler._decompose(
        rc(0, 0), rc(1, 0), rc(0, 1), rc(1, 1), rc(2, 0), rc(2, 1), rc(2, 2)
    )
    out[0], out[1], out[2] = gamma, alpha, beta
    singular[...] = sing
