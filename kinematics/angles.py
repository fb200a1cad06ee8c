"""The angle dictionary: every angle the library reports, read by code, exports and pages.

Each joint angle comes from the reference-compensated relative transform of two segment
frames, decomposed in the ZXY sequence (see :mod:`kinematics.euler`): the rotation about Z is
flexion/extension, about X abduction/adduction, about Y axial rotation. For a right hand the
segment axes are X volar, Y proximal, Z radial; left hands are mirrored into a right hand
before any frame is built, so every sign below holds on both sides.

After compensation the rotation axes of a joint are those of its distal segment in the
reference posture (``R_prox @ R_ref``), so every angle is a rotation away from Ref1 (fingers)
or Ref2 (thumb) about the distal segment's own reference axes.

Signs
-----
- Finger F/E (MCP, PIP, DIP): positive is flexion (the distal segment turns volarly).
- Finger MCP Ab/Ad: positive moves the distal segment toward the ulnar (little-finger) side.
- Thumb F/E (CMC1, MCP1, IP1): rotation about the normal n of the Ref2 thumb plane, so
  within that plane; positive as the thumb curls in Ref2 (toward and across the palm);
  radial abduction of the thumb in its plane is negative CMC1 flexion.
- Thumb Ab/Ad (CMC1, MCP1): rotation about the thumb frame's X, i.e. out of the Ref2 thumb
  plane; positive moves the distal segment toward -n: dorsally when the thumb plane lies
  near the palm plane, so palmar abduction is negative.
- CMC4/CMC5 F/E: positive is palmar flexion of the 4th/5th metacarpal (cupping of the palm).
  The metacarpal frames use MCP-to-MCP aux vectors (docs/method.md, "Segment frames"), so
  the palm joints are coupled: a pure CMC4 flexion also shows as some CMC5 flexion and MCP5
  abduction.
- UJI wrist (wrist frame -> metacarpal 3): positive flexion is palmar flexion, positive
  deviation is ulnar deviation.
- Axial rotation (about Y): positive is right-handed about the proximally pointing long axis.
- Arm angles come from the Vicon Upper Limb model outputs and keep Vicon's signs. A task
  without Upper Limb outputs gets ``wrist_flexion``/``wrist_deviation`` from the UJI wrist
  instead; the QC report's ``wrist_source`` says which ("vicon" or "uji").
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any


@dataclass(frozen=True)
class Angle:
    """One entry of the angle dictionary."""

    name: str  # column name in .mot, CSV and API
    joint: str  # e.g. "MCP2"
    kind: str  # "flexion", "abduction", "axial", "deviation", "arm"
    axis: str  # "Z", "X", "Y" for hand angles; Vicon output and component for arm angles
    sign: str  # what a positive value means
    reference: str  # "Ref1", "Ref2" or "Vicon"
    group: str  # "arm", "wrist", "thumb", "index", "middle", "ring", "little", "palm"
    proximal: str = ""  # proximal segment frame (hand angles)
    distal: str = ""  # distal segment frame (hand angles)
    in_mot: bool = True  # one of the 30 OpenSim coordinates
    limits: tuple[float, float] | None = None  # physiological range, degrees (see LIMITS)

    @property
    def label(self) -> str:
        """``MCP2 flexion``, ``CMC1 abduction``; arm and wrist angles by their name."""
        if self.kind == "arm" or self.joint == "WRIST":
            return self.name.replace("_", " ")
        return f"{self.joint} {self.kind}"


FINGERS = {2: "index", 3: "middle", 4: "ring", 5: "little"}

_FLEX = "flexion positive (distal segment turns volarly)"
_ULNAR = "positive toward the ulnar (little-finger) side"
_THUMB_FLEX = "in the Ref2 thumb plane; positive as the thumb curls (radial abduction negative)"
_THUMB_AB = "out of the Ref2 thumb plane; positive toward -n (palmar abduction negative)"
_AXIAL = "right-handed about the distal segment's proximally pointing long axis"


def _joint_angles(
    joint: str,
    proximal: str,
    distal: str,
    reference: str,
    group: str,
    *,
    abduction: bool,
    in_mot: bool = True,
) -> tuple[Angle, Angle, Angle]:
    """The flexion, abduction and axial entries of one hand joint (Z, X and Y)."""
    low = joint.lower()
    thumb = group == "thumb"
    common: dict[str, Any] = {
        "joint": joint,
        "reference": reference,
        "group": group,
        "proximal": proximal,
        "distal": distal,
    }
    return (
        Angle(
            name=f"{low}_flexion",
            kind="flexion",
            axis="Z",
            sign=_THUMB_FLEX if thumb else _FLEX,
            in_mot=in_mot,
            **common,
        ),
        Angle(
            name=f"{low}_abduction",
            kind="abduction",
            axis="X",
            sign=_THUMB_AB if thumb else _ULNAR,
            in_mot=in_mot and abduction,
            **common,
        ),
        Angle(name=f"{low}_rotation", kind="axial", axis="Y", sign=_AXIAL, in_mot=False, **common),
    )


def _hand_angles() -> list[Angle]:
    joints = [
        _joint_angles("CMC1", "metacarpal2", "metacarpal1", "Ref2", "thumb", abduction=True),
        _joint_angles("MCP1", "metacarpal1", "proximal1", "Ref2", "thumb", abduction=True),
        _joint_angles("IP1", "proximal1", "distal1", "Ref2", "thumb", abduction=False),
    ]
    for f, group in FINGERS.items():
        joints += [
            _joint_angles(
                f"MCP{f}", f"metacarpal{f}", f"proximal{f}", "Ref1", group, abduction=True
            ),
            _joint_angles(f"PIP{f}", f"proximal{f}", f"middle{f}", "Ref1", group, abduction=False),
            _joint_angles(f"DIP{f}", f"middle{f}", f"distal{f}", "Ref1", group, abduction=False),
        ]
    joints += [
        _joint_angles("CMC4", "metacarpal3", "metacarpal4", "Ref1", "palm", abduction=False),
        _joint_angles("CMC5", "metacarpal3", "metacarpal5", "Ref1", "palm", abduction=False),
    ]
    # The UJI wrist: wrist frame -> metacarpal 3. Its F/E and Ab/Ad are named
    # flexion/deviation; they go to the .mot only when the task has no arm outputs.
    wrist: dict[str, Any] = {
        "joint": "WRIST",
        "reference": "Ref1",
        "group": "wrist",
        "proximal": "wrist",
        "distal": "metacarpal3",
    }
    uji_wrist = (
        Angle(
            name="uji_wrist_flexion",
            kind="flexion",
            axis="Z",
            sign="palmar flexion positive",
            in_mot=False,
            **wrist,
        ),
        Angle(
            name="uji_wrist_deviation",
            kind="deviation",
            axis="X",
            sign="ulnar deviation positive",
            in_mot=False,
            **wrist,
        ),
        Angle(
            name="uji_wrist_rotation", kind="axial", axis="Y", sign=_AXIAL, in_mot=False, **wrist
        ),
    )
    return [a for entries in (*joints, uji_wrist) for a in entries]


_WRIST_SOURCE = (
    "Vicon sign; from the UJI wrist (palmar flexion, ulnar deviation positive) when the task "
    "has no Upper Limb outputs (see the report's wrist_source)"
)


def _arm_angle(name: str, joint: str, output: str, sign: str = "Vicon sign") -> Angle:
    return Angle(
        name=name, joint=joint, kind="arm", axis=output, sign=sign, reference="Vicon", group="arm"
    )


ARM_ANGLES: tuple[Angle, ...] = (
    _arm_angle("shoulder_plane", "SHOULDER", "ShoulderAngles X"),
    _arm_angle("shoulder_elevation", "SHOULDER", "ShoulderAngles Y"),
    _arm_angle("shoulder_rotation", "SHOULDER", "ShoulderAngles Z"),
    _arm_angle("elbow_flexion", "ELBOW", "ElbowAngles X"),
    _arm_angle("pro_sup", "ELBOW", "ElbowAngles Y"),
    _arm_angle("wrist_flexion", "WRIST", "WristAngles X", _WRIST_SOURCE),
    _arm_angle("wrist_deviation", "WRIST", "WristAngles Z", _WRIST_SOURCE),
)


def _limits() -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    for f in FINGERS:
        out |= {
            f"mcp{f}_flexion": (-60.0, 110.0),
            f"mcp{f}_abduction": (-45.0, 45.0),
            f"pip{f}_flexion": (-35.0, 130.0),
            f"dip{f}_flexion": (-45.0, 110.0),
        }
        # Degrees of freedom the joint lacks: they show marker and frame errors only.
        out |= {
            k: (-45.0, 45.0)
            for k in (
                f"mcp{f}_rotation",
                f"pip{f}_abduction",
                f"pip{f}_rotation",
                f"dip{f}_abduction",
                f"dip{f}_rotation",
            )
        }
    out |= {
        "cmc1_flexion": (-70.0, 70.0),
        "cmc1_abduction": (-90.0, 60.0),
        "cmc1_rotation": (-70.0, 70.0),
        "mcp1_flexion": (-60.0, 110.0),
        "mcp1_abduction": (-45.0, 45.0),
        "mcp1_rotation": (-45.0, 45.0),
        "ip1_flexion": (-60.0, 120.0),
        "ip1_abduction": (-45.0, 45.0),
        "ip1_rotation": (-45.0, 45.0),
        "cmc4_flexion": (-25.0, 45.0),
        "cmc5_flexion": (-25.0, 55.0),
        "uji_wrist_flexion": (-100.0, 110.0),
        "uji_wrist_deviation": (-50.0, 60.0),
        "uji_wrist_rotation": (-60.0, 60.0),
    }
    for j in ("cmc4", "cmc5"):
        out |= {f"{j}_abduction": (-45.0, 45.0), f"{j}_rotation": (-45.0, 45.0)}
    return out


#: Physiological range of every hand angle, degrees, as measured here (away from the
#: reference postures, signs as above). Beyond it a hand does not go: the value comes from
#: mislabelled markers or a wrong reference. The ranges are the largest passive ranges of
#: motion in the clinical literature with a margin for marker placement; docs/quality.md
#: gives them joint by joint with why. The arm angles, Vicon's, have none.
LIMITS: dict[str, tuple[float, float]] = _limits()

HAND_ANGLES: tuple[Angle, ...] = tuple(replace(a, limits=LIMITS[a.name]) for a in _hand_angles())
ALL_ANGLES: tuple[Angle, ...] = ARM_ANGLES + HAND_ANGLES
BY_NAME: dict[str, Angle] = {a.name: a for a in ALL_ANGLES}

#: The 23 hand coordinates of the .mot and the OpenSim model, in the order they are written.
MOT_HAND_COLUMNS: tuple[str, ...] = tuple(a.name for a in HAND_ANGLES if a.in_mot)
#: The 7 arm coordinates, in the order they are written.
MOT_ARM_COLUMNS: tuple[str, ...] = tuple(a.name for a in ARM_ANGLES)
#: Joints computed by the hand model, each with (proximal, distal, reference).
HAND_JOINTS: tuple[tuple[str, str, str, str], ...] = tuple(
    dict.fromkeys((a.joint, a.proximal, a.distal, a.reference) for a in HAND_ANGLES)
)
GROUPS: tuple[str, ...] = ("arm", "wrist", "thumb", "index", "middle", "ring", "little", "palm")


def as_records() -> list[dict[str, object]]:
    """The dictionary as JSON-ready records (for reports, pages and the API)."""
    return [
        {**a.__dict__, "limits": list(a.limits) if a.limits is not None else None}
        for a in ALL_ANGLES
    ]


#: The model's 25 anatomical angles (the seed paper's): the 23 hand coordinates of the .mot
#: and the UJI wrist's flexion and deviation.
UJI25: tuple[str, ...] = (*MOT_HAND_COLUMNS, "uji_wrist_flexion", "uji_wrist_deviation")
