"""The subject's OpenSim model as data: bodies with their solids, joints and markers.

The model is generated from the session's reference postures (docs/method.md, "Outputs");
:mod:`kinematics.io.osim` writes it as ``model.osim``. Every number and shape comes from this
module and the subject's markers; no third-party model or mesh is used, and all visible
geometry is OpenSim's analytic cylinders, ellipsoids and bricks.

Chain and conventions
---------------------
OpenSim works in metres and radians; the core's millimetres are divided by 1000 here. A
CustomJoint turns its child by successive rotations about *body-fixed* axes of the joint
frame, and places the child as ``parent_offset · R1(q1) · R2(q2) · R3(q3) · child_offset⁻¹``.

- ``thorax`` is welded to ground, its frame as OpenSim's ground: X anterior, Y up, Z right.
- ``shoulder`` (thorax → ``humerus_elevation``: ``shoulder_plane`` about Y, then
  ``shoulder_elevation`` about Z) and ``shoulder_axial`` (→ ``humerus``: ``shoulder_rotation``
  about Y) make the Vicon YZY shoulder. It takes two joints because OpenSim refuses a
  CustomJoint whose rotation axes are collinear (the first and third Y); the intermediate body
  is massless and has no geometry. Arm frames are named as Vicon's: X the mediolateral flexion
  axis (lateral), Y along the segment (proximal), Z the third (posterior).
- ``elbow`` (humerus → ``forearm``): ``elbow_flexion`` about X, then ``pro_sup`` about Y (the
  Vicon XZY sequence, whose Z angle is not exported).
- ``wrist`` (forearm → ``metacarpal3``): the forearm's frame is the UJI wrist frame (origin
  WRC, X volar, Y toward FRA, Z radial), and the joint is built like every hand joint below,
  with the Ref1 wrist transform. Vicon's wrist flexion axis (its X) is that frame's Z and its
  deviation axis (its Z) the frame's X, so ``wrist_flexion`` turns about Z (palmar flexion
  positive) and ``wrist_deviation`` about X (ulnar positive), the signs the UJI wrist angles
  have when they stand in for missing Vicon outputs. The all-zero wrist is the Ref1 wrist.
- Hand joints: each hand body's frame is its segment frame in the combined reference posture
  (:class:`kinematics.hand.HandReference`). A joint's parent offset frame is ``T_ref``, the
  reference relative transform, its child offset the identity, and it turns first about Z
  (F/E), then about X (Ab/Ad), so the child sits at ``parent · T_ref · Rz(γ) · Rx(α)``: the
  library's ``T = T_ref · T_c`` with no axial rotation, and all zeros give the reference
  posture. ``metacarpal2`` is welded to ``metacarpal3``; CMC4/CMC5, PIP, DIP and IP1 have
  flexion only.
- Coordinate names are the ``.mot`` columns.

The arm is not measured by the hand marker set: its lengths are body proportions of the
subject's hand length (wrist centre to middle fingertip along the middle finger), after
Drillis and Contini (hand 0.108, forearm 0.146, upper arm 0.186 and shoulder breadth 0.259
of stature).

Placement in the lab
--------------------
``ground_thorax`` is a 6-degree-of-freedom joint: the thorax turns about its X, then Z, then
Y axis (``thorax_rx``, ``thorax_rz``, ``thorax_ry``) and is moved along the lab axes
(``thorax_tx``, ``thorax_ty``, ``thorax_tz``, metres). The ground frame is the lab frame of
the ``.trc`` files (for Vicon, Z up). The arm's lengths are not measured, so the thorax is
not where the subject's was: its placement is the one that lays the model's markers, posed by
the ``.mot`` angles, on the measured markers, frame by frame (:mod:`kinematics.osim_place`).
With the X-Z-Y order the sequence is singular only when the thorax lies on its side (Z at
±90°), whether the lab's vertical is Z or Y. This joint is not mirrored for left hands.

Left hands
----------
The core works in right-hand space (left sessions are mirrored through the lab plane y = 0).
The left model is the right one mirrored through the body's sagittal plane: every position
``p`` becomes ``S p`` and every frame rotation ``R`` becomes ``S R S`` with
``S = diag(1, 1, -1)`` in every body's coordinates, and every joint axis ``a`` becomes
``-S a`` (``S · R(a, q) · S = R(-S a, q)``). So the same ``.mot`` values drive the mirror-image
motion; hand frames become X volar, Y proximal, Z ulnar. The model is named
``<subject>_left_mirrored`` and says so in a comment and in its credits.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Mapping
from dataclasses import replace

import numpy as np

from kinematics import __version__
from kinematics.angles import FINGERS, HAND_ANGLES
from kinematics.errors import KinematicsInputError
from kinematics.hand import JOINTS, HandReference
from kinematics.io.osim_parts import (
    MIRROR,
    Axis,
    Body,
    Frame,
    Geometry,
    Joint,
    Marker,
    OsimModel,
)
from kinematics.markers import HAND_MARKERS, display_name

_S = MIRROR  # the mirror, in every body's coordinates
_X, _Y, _Z = np.eye(3)
# Vicon-named axes (X lateral, Y proximal, Z posterior) in the thorax frame and in the UJI
# wrist frame: both are this rotation (its columns are the Vicon axes).
_VICON_AXES = np.column_stack((_Z, _Y, -_X))

# Body proportions, as multiples of the hand length (Drillis and Contini; see module doc).
_FOREARM = 0.146 / 0.108
_UPPER_ARM = 0.186 / 0.108
_SHOULDER_HALF_BREADTH = 0.5 * 0.259 / 0.108

_ARM = (0.80, 0.80, 0.84)

#: The thorax's placement in the lab (the ``ground_thorax`` joint): rotations about its X,
#: then Z, then Y (degrees in the ``.mot``), then translations along the lab axes (metres).
PLACEMENT_COORDINATES: tuple[str, ...] = (
    "thorax_rx",
    "thorax_rz",
    "thorax_ry",
    "thorax_tx",
    "thorax_ty",
    "thorax_tz",
)

#: Body of every marker (canonical names); the wrist markers ride on the forearm.
MARKER_BODIES: dict[str, str] = {
    "CMC1": "metacarpal1",
    "MCP1B": "metacarpal1",
    "MCP1A": "proximal1",
    "IP1": "distal1",
    "FT1": "distal1",
    **{f"CMC{f}": f"metacarpal{f}" for f in FINGERS},
    **{f"MCP{f}": f"proximal{f}" for f in FINGERS},
    **{f"PIP{f}": f"middle{f}" for f in FINGERS},
    **{f"DIP{f}": f"distal{f}" for f in FINGERS},
    **{f"FT{f}": f"distal{f}" for f in FINGERS},
    **{m: "forearm" for m in ("WRC", "WRA", "WRB", "FRA")},
}


# --- the model in right-hand space -------------------------------------------------------


def _cylinder(length_mm: float, radius_mm: float, direction: float = -1.0) -> Geometry:
    """A cylinder from the body origin along ``direction`` · Y (−1: toward the distal end)."""
    half = length_mm / 2000.0
    return Geometry("Cylinder", (radius_mm / 1000.0, half), Frame.at((0.0, direction * half, 0.0)))


def _distance(p: Mapping[str, np.ndarray], a: str, b: str) -> float:
    return float(np.linalg.norm(p[a] - p[b]))


def _hand_length_mm(p: Mapping[str, np.ndarray]) -> float:
    chain = ("WRC", "MCP3", "PIP3", "DIP3", "FT3")
    return sum(_distance(p, a, b) for a, b in zip(chain, chain[1:], strict=False))


def _hand_bodies(reference: HandReference) -> list[Body]:
    p, frames = reference.posture, reference.segment_frames
    gaps = [_distance(p, f"MCP{f}", f"MCP{f + 1}") for f in (2, 3, 4)]
    width = {2: gaps[0], 3: (gaps[0] + gaps[1]) / 2, 4: (gaps[1] + gaps[2]) / 2, 5: gaps[2]}
    width[1] = 1.1 * width[2]
    ends = {
        "metacarpal1": ("CMC1", "MCP1A", 0.30),
        "proximal1": ("MCP1A", "IP1", 0.42),
        "distal1": ("IP1", "FT1", 0.36),
        **{f"metacarpal{f}": (f"CMC{f}", f"MCP{f}", 0.25) for f in FINGERS},
        **{f"proximal{f}": (f"MCP{f}", f"PIP{f}", 0.42) for f in FINGERS},
        **{f"middle{f}": (f"PIP{f}", f"DIP{f}", 0.38) for f in FINGERS},
        **{f"distal{f}": (f"DIP{f}", f"FT{f}", 0.34) for f in FINGERS},
    }
    bodies = {
        name: [_cylinder(_distance(p, a, b), share * width[int(name[-1])])]
        for name, (a, b, share) in ends.items()
    }
    # The palm: a brick on metacarpal 3 spanning the CMC and MCP rows.
    to_m3 = np.linalg.inv(frames["metacarpal3"])
    row = np.stack([p[f"{j}{f}"] for j in ("CMC", "MCP") for f in FINGERS])
    local = row @ to_m3[:3, :3].T + to_m3[:3, 3]
    breadth = _distance(p, "MCP2", "MCP5")
    half = (0.12 * breadth, 0.5 * np.ptp(local[:, 1]), 0.5 * (np.ptp(local[:, 2]) + width[3]))
    bodies["metacarpal3"].append(
        Geometry(
            "Brick",
            tuple(float(h) / 1000.0 for h in half),
            Frame.at(local.mean(axis=0) / 1000.0),
            (0.84, 0.78, 0.70),
        )
    )
    order = [s for s in frames if s in bodies]
    return [Body(s, tuple(bodies[s])) for s in order]


def _arm(reference: HandReference) -> tuple[list[Body], list[Joint]]:
    p = reference.posture
    hand_mm, breadth_mm = _hand_length_mm(p), _distance(p, "MCP2", "MCP5")
    hand = hand_mm / 1000.0
    forearm, upper = _FOREARM * hand, _UPPER_ARM * hand
    shoulder = np.array([0.0, -0.2 * hand, _SHOULDER_HALF_BREADTH * hand])
    thorax = Geometry(
        "Ellipsoid",
        (0.55 * hand, 1.45 * hand, 0.85 * shoulder[2]),
        Frame.at((0.0, -1.25 * hand, 0.0)),
        _ARM,
    )
    bodies = [
        Body("thorax", (thorax,)),
        Body("humerus_elevation"),
        Body("humerus", (replace(_cylinder(_UPPER_ARM * hand_mm, 0.6 * breadth_mm), color=_ARM),)),
        Body(
            "forearm", (replace(_cylinder(_FOREARM * hand_mm, 0.5 * breadth_mm, 1.0), color=_ARM),)
        ),
    ]
    joints = [
        Joint(
            "ground_thorax",
            "ground",
            "thorax",
            Frame.at((0.0, 0.0, 0.0)),
            None,
            tuple(Axis(c, a) for c, a in zip(PLACEMENT_COORDINATES[:3], (_X, _Z, _Y), strict=True)),
            tuple(Axis(c, a) for c, a in zip(PLACEMENT_COORDINATES[3:], np.eye(3), strict=True)),
        ),
        Joint(
            "shoulder",
            "thorax",
            "humerus_elevation",
            Frame.at(shoulder, _VICON_AXES),
            None,
            (Axis("shoulder_plane", _Y), Axis("shoulder_elevation", _Z), Axis("", _X)),
        ),
        Joint(
            "shoulder_axial",
            "humerus_elevation",
            "humerus",
            Frame.at((0.0, 0.0, 0.0)),
            None,
            (Axis("shoulder_rotation", _Y), Axis("", _X), Axis("", _Z)),
        ),
        Joint(
            "elbow",
            "humerus",
            "forearm",
            Frame.at((0.0, -upper, 0.0)),
            Frame.at((0.0, forearm, 0.0), _VICON_AXES),
            (Axis("elbow_flexion", _X), Axis("pro_sup", _Y), Axis("", _Z)),
        ),
    ]
    return bodies, joints


def _hand_joints(reference: HandReference) -> list[Joint]:
    in_mot = {a.name for a in HAND_ANGLES if a.in_mot}
    frames = reference.segment_frames
    joints = [
        Joint(
            "wrist",
            "forearm",
            "metacarpal3",
            Frame.of(reference.joint_transforms["WRIST"]),
            None,
            (Axis("wrist_flexion", _Z), Axis("wrist_deviation", _X), Axis("", _Y)),
        ),
        Joint(
            "cmc2",
            "metacarpal3",
            "metacarpal2",
            Frame.of(np.linalg.solve(frames["metacarpal3"], frames["metacarpal2"])),
        ),
    ]
    for joint, proximal, distal, _ in JOINTS:
        if joint == "WRIST":
            continue
        low = joint.lower()
        flexion, abduction = f"{low}_flexion", f"{low}_abduction"
        joints.append(
            Joint(
                low,
                proximal,
                distal,
                Frame.of(reference.joint_transforms[joint]),
                None,
                (
                    Axis(flexion, _Z),
                    Axis(abduction if abduction in in_mot else "", _X),
                    Axis("", _Y),
                ),
            )
        )
    return joints


def _markers(
    reference: HandReference, interpolated: Collection[str], side: str
) -> tuple[Marker, ...]:
    out = []
    for name in HAND_MARKERS:
        if name in interpolated or name not in reference.posture:
            continue
        body = MARKER_BODIES[name]
        frame = reference.segment_frames["wrist" if body == "forearm" else body]
        local = np.linalg.solve(frame, np.append(reference.posture[name], 1.0))[:3]
        out.append(Marker(display_name(name, side), body, local / 1000.0))
    return tuple(out)


def _mirrored(model: OsimModel) -> OsimModel:
    def body(b: Body) -> Body:
        return Body(b.name, tuple(replace(g, frame=g.frame.mirrored()) for g in b.geometry))

    def joint(j: Joint) -> Joint:
        if j.parent == "ground":  # the placement in the lab is a proper motion: not mirrored
            return j
        return replace(
            j,
            parent_offset=j.parent_offset.mirrored(),
            child_offset=None if j.child_offset is None else j.child_offset.mirrored(),
            rotations=tuple(Axis(a.coordinate, -_S @ a.axis) for a in j.rotations),
        )

    return replace(
        model,
        bodies=tuple(body(b) for b in model.bodies),
        joints=tuple(joint(j) for j in model.joints),
        markers=tuple(replace(m, location=_S @ m.location) for m in model.markers),
    )


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_") or "subject"


def build_model(
    reference: HandReference, *, subject: str = "subject", interpolated: Collection[str] = ()
) -> OsimModel:
    """The subject's model from its reference postures.

    Parameters
    ----------
    reference : HandReference
        Reference posture in right-hand space; ``reference.side`` decides the mirroring.
    subject : str
        Subject name; the model is ``<subject>_right`` or ``<subject>_left_mirrored``.
    interpolated : collection of str
        Canonical names of markers that were interpolated, not measured (CMC3/CMC4): they
        are left out of the MarkerSet.
    """
    side = reference.side
    if side not in ("right", "left"):
        raise KinematicsInputError(f"OpenSim model: side {side!r}; expected 'right' or 'left'")
    arm_bodies, arm_joints = _arm(reference)
    how = (
        "a LEFT hand: the right-hand-space model mirrored through the sagittal plane "
        "(z -> -z in every body frame; hand frames X volar, Y proximal, Z ulnar), so the "
        "same .mot values drive the mirror-image motion"
        if side == "left"
        else "a right hand"
    )
    model = OsimModel(
        name=f"{_safe_name(subject)}_{'left_mirrored' if side == 'left' else 'right'}",
        side=side,
        bodies=tuple(arm_bodies + _hand_bodies(reference)),
        joints=tuple(arm_joints + _hand_joints(reference)),
        markers=_markers(reference, interpolated, side),
        credits=(
            f"Generated by ujihand {__version__} (kinematics.io.osim) from the subject's Ref1 "
            f"and Ref2 markers: UJI-Hand model joined to the Vicon Upper Limb angles; {how}. "
            "Arm lengths are body proportions of the measured hand length."
        ),
    )
    return _mirrored(model) if side == "left" else model
