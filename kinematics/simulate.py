"""Synthetic sessions from a forward-kinematics hand: the ground truth recovery is tested on.

The generator is independent of the angle-recovery code: it has its own rotations and its
own frame construction, and it builds every segment *from the angles* rather than from the
markers. Conventions are those of ``HAND_MODEL.md``, stated once here.

Frames and joints
-----------------
Every segment has a frame ``H = [X Y Z origin]`` (segment -> lab, millimetres) with, for a
right hand, X volar, Y proximal (from the distal marker to the proximal one), Z radial, the
origin at the proximal marker. A joint with reference relative transform ``T_ref`` and angles
(flexion γ, abduction α, axial β) places its distal segment at::

    H_distal = H_proximal @ T_ref @ Rz(γ) @ Rx(α) @ Ry(β)

so every angle is 0 in the reference posture and the ZXY decomposition of
``T_ref⁻¹ @ H_proximal⁻¹ @ H_distal`` returns (γ, α, β). ``Rz``, ``Rx``, ``Ry`` are the
usual right-handed rotations (``Rz(γ)`` turns X toward Y).

The chain, proximal to distal: forearm (``wrist`` frame, from the wrist and forearm markers)
-> metacarpal 3 (the UJI wrist, 3 rotations) -> the palm, rigid with metacarpal 3, carrying
metacarpal 2 rigidly and metacarpals 4 and 5 through one flexion each (CMC4, CMC5) ->
proximal phalanx f (MCP: flexion, abduction) -> middle f (PIP) -> distal f (DIP). The thumb
hangs from metacarpal 2: thumb metacarpal (CMC1, 3 rotations) -> proximal phalanx (MCP1:
flexion, abduction) -> distal phalanx (IP1: flexion).

Why the default geometry is shaped as it is
-------------------------------------------
The recovery builds frames from markers (``Y = unit(P_prox − P_dist)``,
``X = unit(Y × aux)``, ``Z = X × Y``). It is exact only when each true frame *is* the one
its markers define, so the default hand obeys these rules:

- the metacarpals 2..5 are parallel to the palm's Y and their MCP heads lie at the same
  palm Y, so every transverse MCP vector is perpendicular to every metacarpal;
- CMC3 and CMC4 lie on the CMC2–CMC5 line at 1/3 and 2/3, where interpolation puts them.
  With the two rules above the MCP heads must then lie on one straight line in the palm's
  X–Z plane: the transverse arch is a straight slant (ulnar heads slightly volar);
- reference joint rotations of the fingers and of the thumb MCP/IP are pure flexions;
- the thumb's reference curl is a clear flexion, so the Ref2 thumb plane is the thumb
  metacarpal's X–Y plane and its normal is the metacarpal's +Z; MCP1B sits on that normal
  (``mcp1b_angle_deg = 0``).

Options break the rules on purpose:

- ``cmc45_amplitude_deg``: CMC4/CMC5 flexion moves MCP4 and MCP5, so the aux vectors of
  metacarpals 3–5 turn away from their frames' Z; the recovered metacarpal frames are then
  off by a varying turn about their own long axes (MCP3–5, PIP/DIP3–5, CMC4/5 and the UJI
  wrist axial rotation are inexact).
- ``mcp1b_angle_deg``: MCP1B off the plane normal. MCP1B − MCP1A stays perpendicular to the
  thumb metacarpal, so that frame (and CMC1) stays exact, but not to the proximal phalanx:
  MCP1 axial rotation and the IP1 angles are inexact; MCP1 flexion/abduction stay exact.
- ``cmc34_offset_mm``: CMC3/CMC4 off the interpolation line (by default dorsally, along −X
  of their own metacarpal frames, which keeps every frame exact with the measured markers).
  Interpolated markers give metacarpal 3/4 frames off by a turn that is constant in the
  palm; it cancels in ``T_ref⁻¹ @ T`` wherever the metacarpal is the proximal segment, so it
  shows only in the angles into metacarpal 3/4 (the UJI wrist; CMC4 once it flexes).

Left hands are generated as right hands and every marker is mirrored through the lab plane
x = 0 (deliberately not the plane the recovery mirrors through).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kinematics.angles import HAND_ANGLES, MOT_ARM_COLUMNS
from kinematics.capture import Capture, Channel
from kinematics.errors import KinematicsInputError
from kinematics.io.vicon_csv import write_vicon_csv

SUBJECT = "SIM01"
FINGERS = (2, 3, 4, 5)
STATIC_FRAMES = 60

#: Unscaled geometry (mm, degrees). Metacarpals 3 and 4 are derived from 2 and 5.
_PALM = {"z2": 26.0, "z5": -25.0, "x2": 0.0, "x5": 3.0, "L2": 68.0, "L5": 53.0}
_PHALANGES = {
    2: (45.0, 26.0, 20.0),
    3: (50.0, 31.0, 22.0),
    4: (47.0, 30.0, 22.0),
    5: (37.0, 22.0, 19.0),
}
_THUMB = (46.0, 32.0, 26.0)  # CMC1-MCP1A, MCP1A-IP1, IP1-FT1
_REF_FLEXION = {"mcp": 3.0, "pip": 5.0, "dip": 3.0, "mcp1": 15.0, "ip1": 20.0}
_CMC1_OFFSET = (12.0, 10.0, 18.0)  # CMC2 -> CMC1 in metacarpal-2 coordinates
_CMC1_ROTATION = (15.0, -35.0, 50.0)  # Rz, Rx, Ry: flexed, radially abducted, pronated
_WRIST_OFFSET = (4.0, -30.0, -3.0)  # WRC -> CMC3 in wrist coordinates
_WRIST_ROTATION = (-8.0, 4.0, 6.0)  # Rz, Rx, Ry
_FOREARM_MM, _BAR_HALF_MM, _MCP1B_MM = 60.0, 30.0, 12.0


@dataclass(frozen=True)
class SimulatedSession:
    """One synthetic session and its truth.

    Attributes
    ----------
    ref1, ref2, task : Capture
        The two static references and the task, markers in millimetres.
    true_angles : dict of str to ndarray, each shape (n_frames,)
        Task angles in degrees: every name of :data:`kinematics.angles.HAND_ANGLES` (0 for
        a degree of freedom the joint lacks) and the 7 arm columns.
    reference_angles : dict of str to dict of str to float
        ``"ref1"`` and ``"ref2"``: the constant hand angles of each static capture.
    segment_frames : dict of str to dict of str to ndarray, each shape (n_frames, 4, 4)
        ``"ref1"``, ``"ref2"``, ``"task"``: lab transforms of ``wrist``, ``metacarpal1..5``,
        ``proximal1..5``, ``middle2..5``, ``distal1..5``. For a left hand they are the
        mirrored right-hand frames with Z negated (X volar, Y proximal, Z ulnar), so they
        stay proper rotations; their abduction and axial angles change sign.
    hand : str
        ``"right"`` or ``"left"``.
    params : dict
        JSON-ready: seed, options, scale, geometry, amplitudes.
    """

    ref1: Capture
    ref2: Capture
    task: Capture
    true_angles: dict[str, np.ndarray]
    reference_angles: dict[str, dict[str, float]]
    segment_frames: dict[str, dict[str, np.ndarray]]
    hand: str
    params: dict[str, Any]


# --- rotations and frames --------------------------------------------------------------


def _rot(axis: int, deg: np.ndarray | float) -> np.ndarray:
    """Homogeneous rotation about one axis, shape ``(..., 4, 4)``."""
    a = np.radians(np.asarray(deg, dtype=float))
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out = np.zeros(a.shape + (4, 4))
    out[..., axis, axis] = out[..., 3, 3] = 1.0
    out[..., i, i] = out[..., j, j] = c
    out[..., i, j], out[..., j, i] = -s, s
    return out


def _zxy(gamma: np.ndarray | float, alpha: np.ndarray | float, beta: np.ndarray | float):
    """``Rz(γ) @ Rx(α) @ Ry(β)`` in degrees, shape ``(..., 4, 4)``."""
    return _rot(2, gamma) @ _rot(0, alpha) @ _rot(1, beta)


def _trans(v: Any) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = v
    return out


def _frame(proximal: np.ndarray, distal: np.ndarray, aux: np.ndarray) -> np.ndarray:
    """The HAND_MODEL §3 construction, shape ``(..., 4, 4)``; used on the reference geometry."""
    y = proximal - distal
    y = y / np.linalg.norm(y, axis=-1, keepdims=True)
    x = np.cross(y, aux)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    out = np.zeros(proximal.shape[:-1] + (4, 4))
    out[..., :3, 0], out[..., :3, 1], out[..., :3, 2] = x, y, np.cross(x, y)
    out[..., :3, 3], out[..., 3, 3] = proximal, 1.0
    return out


def _point(h: np.ndarray, local: Any) -> np.ndarray:
    """Lab position of a point fixed in a segment: ``(n, 4, 4)``, ``(3,)`` -> ``(n, 3)``."""
    return h[:, :3, :3] @ np.asarray(local, dtype=float) + h[:, :3, 3]


def _axis_angle(axis: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """Rotations about one fixed unit axis (Rodrigues), shape ``(n, 4, 4)``."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    a = np.radians(deg)[:, None, None]
    out = np.tile(np.eye(4), (deg.shape[0], 1, 1))
    out[:, :3, :3] += np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)
    return out


# --- geometry --------------------------------------------------------------------------


def _geometry(rng: np.random.Generator, cmc34_offset: np.ndarray, mcp1b_angle_deg: float):
    """Subject geometry: palm points, reference transforms and lengths (mm)."""
    s = float(rng.uniform(0.9, 1.1))
    p = {k: v + float(rng.uniform(-1.5, 1.5)) for k, v in _PALM.items()}
    # Metacarpals 3 and 4 are placed where interpolation puts CMC3/CMC4 (see module doc).
    mcp, length = {}, {}
    for f in FINGERS:
        w = (f - 2) / 3.0
        mcp[f] = s * np.array(
            [p["x2"] + w * (p["x5"] - p["x2"]), 0.0, p["z2"] + w * (p["z5"] - p["z2"])]
        )
        length[f] = s * (p["L2"] + w * (p["L5"] - p["L2"]))
    cmc = {f: mcp[f] + np.array([0.0, length[f], 0.0]) for f in FINGERS}
    aux = {2: mcp[2] - mcp[3], 3: mcp[2] - mcp[4], 4: mcp[3] - mcp[5], 5: mcp[4] - mcp[5]}
    palm_mc = {f: _frame(cmc[f], mcp[f], aux[f]) for f in FINGERS}  # metacarpal f in palm
    for f in (3, 4):
        # The offset is given in the metacarpal's own frame. Dorsal (-X) is perpendicular to
        # both its long axis and its MCP vector, so the displaced markers still define a
        # frame the recovery rebuilds exactly.
        cmc[f] = cmc[f] + palm_mc[f][:3, :3] @ cmc34_offset
        palm_mc[f] = _frame(cmc[f], mcp[f], aux[f])
    phal = {f: s * np.array(_PHALANGES[f]) * rng.uniform(0.96, 1.04, 3) for f in FINGERS}
    thumb = s * np.array(_THUMB) * rng.uniform(0.96, 1.04, 3)
    phi = np.radians(mcp1b_angle_deg)
    return {
        "scale": s,
        "mcp": mcp,
        "cmc": cmc,
        "palm_mc": palm_mc,
        "mc_length": {f: float(np.linalg.norm(cmc[f] - mcp[f])) for f in FINGERS},
        "phalanges": phal,
        "thumb": thumb,
        "wrist_ref": _trans(s * np.array(_WRIST_OFFSET)) @ _zxy(*_WRIST_ROTATION),
        "cmc1_ref": _trans(s * np.array(_CMC1_OFFSET)) @ _zxy(*_CMC1_ROTATION),
        "mcp1b": np.array([0.0, -thumb[0], 0.0])
        + _MCP1B_MM * np.array([np.sin(phi), 0.0, np.cos(phi)]),
    }


def _pose(geo: dict[str, Any], ang: dict[str, np.ndarray], wrist: np.ndarray):
    """Segment frames and markers of a right hand; ``wrist`` is ``(n, 4, 4)``."""
    pm = geo["palm_mc"]
    fr: dict[str, np.ndarray] = {"wrist": wrist}
    # The wrist rotation acts in metacarpal-3 coordinates (about CMC3), as the UJI wrist
    # angle is measured; the rest of the palm follows metacarpal 3 rigidly.
    fr["metacarpal3"] = (
        wrist
        @ geo["wrist_ref"]
        @ _zxy(ang["uji_wrist_flexion"], ang["uji_wrist_deviation"], ang["uji_wrist_rotation"])
    )
    palm = fr["metacarpal3"] @ np.linalg.inv(pm[3])
    fr["metacarpal2"] = palm @ pm[2]
    for f in (4, 5):
        fr[f"metacarpal{f}"] = (
            fr["metacarpal3"] @ (np.linalg.inv(pm[3]) @ pm[f]) @ _rot(2, ang[f"cmc{f}_flexion"])
        )
    m: dict[str, np.ndarray] = {}
    for f in FINGERS:
        lp, lm, ld = geo["phalanges"][f]
        fr[f"proximal{f}"] = (
            fr[f"metacarpal{f}"]
            @ _trans([0.0, -geo["mc_length"][f], 0.0])
            @ _rot(2, _REF_FLEXION["mcp"] + ang[f"mcp{f}_flexion"])
            @ _rot(0, ang[f"mcp{f}_abduction"])
        )
        fr[f"middle{f}"] = (
            fr[f"proximal{f}"]
            @ _trans([0.0, -lp, 0.0])
            @ _rot(2, _REF_FLEXION["pip"] + ang[f"pip{f}_flexion"])
        )
        fr[f"distal{f}"] = (
            fr[f"middle{f}"]
            @ _trans([0.0, -lm, 0.0])
            @ _rot(2, _REF_FLEXION["dip"] + ang[f"dip{f}_flexion"])
        )
        m[f"CMC{f}"] = fr[f"metacarpal{f}"][:, :3, 3]
        m[f"MCP{f}"] = fr[f"proximal{f}"][:, :3, 3]
        m[f"PIP{f}"] = fr[f"middle{f}"][:, :3, 3]
        m[f"DIP{f}"] = fr[f"distal{f}"][:, :3, 3]
        m[f"FT{f}"] = _point(fr[f"distal{f}"], [0.0, -ld, 0.0])
    l1, l2, l3 = geo["thumb"]
    fr["metacarpal1"] = (
        fr["metacarpal2"]
        @ geo["cmc1_ref"]
        @ _zxy(ang["cmc1_flexion"], ang["cmc1_abduction"], ang["cmc1_rotation"])
    )
    fr["proximal1"] = (
        fr["metacarpal1"]
        @ _trans([0.0, -l1, 0.0])
        @ _rot(2, _REF_FLEXION["mcp1"] + ang["mcp1_flexion"])
        @ _rot(0, ang["mcp1_abduction"])
    )
    fr["distal1"] = (
        fr["proximal1"]
        @ _trans([0.0, -l2, 0.0])
        @ _rot(2, _REF_FLEXION["ip1"] + ang["ip1_flexion"])
    )
    m["CMC1"] = fr["metacarpal1"][:, :3, 3]
    m["MCP1A"] = fr["proximal1"][:, :3, 3]
    m["MCP1B"] = _point(fr["metacarpal1"], geo["mcp1b"])
    m["IP1"] = fr["distal1"][:, :3, 3]
    m["FT1"] = _point(fr["distal1"], [0.0, -l3, 0.0])
    m["WRC"] = wrist[:, :3, 3]
    m["WRA"] = _point(wrist, [0.0, 0.0, _BAR_HALF_MM])
    m["WRB"] = _point(wrist, [0.0, 0.0, -_BAR_HALF_MM])
    m["FRA"] = _point(wrist, [0.0, _FOREARM_MM, 0.0])
    return fr, m


# --- postures and motion ---------------------------------------------------------------


def _min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def _bump(tau: np.ndarray, timing: Any) -> np.ndarray:
    """0 -> 1 -> 0 with minimum-jerk ramps; ``timing`` = (on, reached, release, off) in [0, 1]."""
    on, reached, release, off = timing
    return _min_jerk((tau - on) / (reached - on)) - _min_jerk((tau - release) / (off - release))


def _zero_angles(n: int) -> dict[str, np.ndarray]:
    return {a.name: np.zeros(n) for a in HAND_ANGLES}


def _static_angles(which: str, n: int) -> dict[str, np.ndarray]:
    """Ref1: fingers, CMC4/5 and wrist at 0, thumb flat beside the index. Ref2: thumb at 0."""
    ang = _zero_angles(n)
    if which == "ref1":
        values = {
            "cmc1_flexion": -10.0,
            "cmc1_abduction": 20.0,
            "cmc1_rotation": -30.0,
            "mcp1_flexion": -5.0,
            "ip1_flexion": -5.0,
        }
    else:
        values = {"uji_wrist_flexion": -10.0, "uji_wrist_deviation": 5.0}
        for f in FINGERS:
            values |= {f"mcp{f}_flexion": 15.0, f"pip{f}_flexion": 15.0, f"dip{f}_flexion": 10.0}
    for name, v in values.items():
        ang[name] += v
    return ang


def _grasp_amplitudes(rng: np.random.Generator, cmc45: float) -> dict[str, float]:
    """Peak grasp angles (degrees); the draw order is fixed so a seed gives one hand."""
    amp: dict[str, float] = {}
    for f in FINGERS:
        amp[f"mcp{f}_flexion"] = rng.uniform(35.0, 65.0)
        amp[f"mcp{f}_abduction"] = rng.uniform(-10.0, 10.0)
        amp[f"pip{f}_flexion"] = rng.uniform(45.0, 80.0)
        amp[f"dip{f}_flexion"] = rng.uniform(15.0, 45.0)
    amp["cmc1_flexion"] = rng.uniform(15.0, 35.0)
    amp["cmc1_abduction"] = rng.uniform(-30.0, -10.0)
    amp["cmc1_rotation"] = rng.uniform(10.0, 30.0)
    amp["mcp1_flexion"] = rng.uniform(10.0, 35.0)
    amp["mcp1_abduction"] = rng.uniform(-8.0, 8.0)
    amp["ip1_flexion"] = rng.uniform(10.0, 45.0)
    amp["uji_wrist_flexion"] = rng.choice([-1.0, 1.0]) * rng.uniform(10.0, 20.0)
    amp["uji_wrist_deviation"] = rng.choice([-1.0, 1.0]) * rng.uniform(5.0, 15.0)
    amp["uji_wrist_rotation"] = rng.uniform(-5.0, 5.0)
    amp["cmc4_flexion"] = 0.5 * cmc45
    amp["cmc5_flexion"] = cmc45
    return {k: float(v) for k, v in amp.items()}


def _timings(rng: np.random.Generator, names: Any) -> dict[str, tuple[float, ...]]:
    lows, highs = (0.05, 0.40, 0.55, 0.85), (0.15, 0.48, 0.62, 0.95)
    return {
        k: tuple(float(rng.uniform(lo, hi)) for lo, hi in zip(lows, highs, strict=True))
        for k in names
    }


def _columns(*axes: Any) -> np.ndarray:
    return np.array(axes, dtype=float).T


# Forearm orientations in the lab (z up, y forward): palm down on the table, and semi-prone
# (palm facing medially, thumb up).
_R_TABLE = _columns((0, 0, -1), (0, -1, 0), (-1, 0, 0))
_R_SEMI = _columns((-1, 0, 0), (0, -1, 0), (0, 0, 1))


def _wrist_pose(rotation: np.ndarray, origin: np.ndarray) -> np.ndarray:
    out = np.zeros(rotation.shape[:-2] + (4, 4))
    out[..., :3, :3], out[..., :3, 3], out[..., 3, 3] = rotation, origin, 1.0
    return out


def _static_wrist(which: str, n: int) -> np.ndarray:
    if which == "ref1":
        rot, origin = _R_TABLE, np.array([300.0, 100.0, 780.0])
    else:
        rot = _axis_angle(np.array([0.0, 0.0, 1.0]), np.array([30.0]))[0, :3, :3] @ _R_SEMI
        rot = rot @ _rot(1, -20.0)[:3, :3]
        origin = np.array([120.0, 380.0, 960.0])
    return np.tile(_wrist_pose(rot, origin), (n, 1, 1))


def _task_wrist(tau: np.ndarray, pronation: np.ndarray) -> np.ndarray:
    """The forearm carries the hand rigidly: ~400 mm of transport and ~45° of turn."""
    axis = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    rot = _axis_angle(axis, 45.0 * _min_jerk(tau))[:, :3, :3] @ _R_SEMI
    rot = rot @ _rot(1, -35.0 * pronation)[:, :3, :3]
    origin = np.array([250.0, 150.0, 850.0]) + _min_jerk(tau)[:, None] * [-180.0, 320.0, 140.0]
    return _wrist_pose(rot, origin)


def _arm_outputs(tau: np.ndarray, pronation: np.ndarray, ang: dict[str, np.ndarray]):
    """Vicon Upper Limb outputs (degrees, 3 components each); the wrist carries the truth."""
    reach, lift = _min_jerk(tau), _bump(tau, (0.05, 0.45, 0.6, 0.95))
    return {
        "ShoulderAngles": np.stack([35 + 20 * reach, 30 + 18 * lift, 12 - 10 * reach], axis=1),
        "ElbowAngles": np.stack(
            [95 - 40 * reach, 10 + 35 * pronation, 3 * np.sin(np.pi * tau)], axis=1
        ),
        "WristAngles": np.stack(
            [ang["uji_wrist_flexion"], ang["uji_wrist_rotation"], ang["uji_wrist_deviation"]],
            axis=1,
        ),
    }


# --- captures --------------------------------------------------------------------------

_WRIST_MARKERS = ("WRA", "WRB", "WRC", "FRA")
_HAND_MARKERS = ("CMC1", "MCP1A", "MCP1B", "IP1", "FT1") + tuple(
    f"{j}{f}" for f in FINGERS for j in ("CMC", "MCP", "PIP", "DIP", "FT")
)
_MIRROR = np.diag([-1.0, 1.0, 1.0, 1.0])  # the lab plane x = 0
_FLIP_Z = np.diag([1.0, 1.0, -1.0, 1.0])


def _capture(
    source: str,
    markers: dict[str, np.ndarray],
    rate_hz: float,
    side: str,
    noise: tuple[np.random.Generator, float],
    omit_cmc34: bool,
    outputs: dict[str, np.ndarray] | None = None,
) -> Capture:
    rng, sigma = noise
    names = [(f"{side}{w}", w) for w in _WRIST_MARKERS] + [(h, h) for h in _HAND_MARKERS]
    channels = []
    for label, key in names:
        values = markers[key]
        if sigma > 0.0:
            # Drawn before omitting CMC3/CMC4 so the other markers get the same noise.
            values = values + rng.normal(0.0, sigma, values.shape)
        if omit_cmc34 and key in ("CMC3", "CMC4"):
            continue
        if side == "L":
            values = values * _MIRROR.diagonal()[:3]
        channels.append(Channel(f"{SUBJECT}:{label}", label, SUBJECT, "mm", values))
    model = tuple(
        Channel(f"{SUBJECT}:{side}{k}", f"{side}{k}", SUBJECT, "deg", v)
        for k, v in (outputs or {}).items()
    )
    n = next(iter(markers.values())).shape[0]
    return Capture(
        source, "vicon-csv", float(rate_hz), np.arange(1, n + 1), "mm", tuple(channels), model
    )


# --- public API ------------------------------------------------------------------------


def simulate_session(
    *,
    seed: int = 0,
    hand: str = "right",
    omit_cmc34: bool = False,
    noise_mm: float = 0.0,
    duration_s: float = 3.0,
    rate_hz: float = 100.0,
    posture: str = "grasp",
    cmc45_amplitude_deg: float = 0.0,
    mcp1b_angle_deg: float = 0.0,
    cmc34_offset_mm: float | Sequence[float] = 0.0,
    axial: bool = True,
) -> SimulatedSession:
    """Generate Ref1, Ref2 and one task of a synthetic subject, with the true angles.

    Parameters
    ----------
    seed : int
        Draws the subject's size (overall scale 0.9–1.1, segment lengths ±4 %), the grasp
        amplitudes and timing, and the marker noise; the same seed gives the same session.
    hand : {"right", "left"}
        A left hand is the right hand mirrored through the lab plane x = 0.
    omit_cmc34 : bool
        Leave the CMC3 and CMC4 markers out of every capture.
    noise_mm : float
        Standard deviation of independent Gaussian noise on every marker coordinate of
        every frame (static captures included), millimetres.
    duration_s, rate_hz : float
        Task length and frame rate; the task has ``round(duration_s * rate_hz)`` frames and
        the static captures 60.
    posture : {"grasp", "reference"}
        ``"grasp"``: minimum-jerk profiles from the reference to a grasp and back.
        ``"reference"``: every hand angle stays 0 (the hand still moves in the lab).
    cmc45_amplitude_deg : float
        Peak CMC5 flexion of the grasp (CMC4 gets half); 0 keeps the recovery exact.
    mcp1b_angle_deg : float
        Angle of MCP1B about the thumb metacarpal's long axis, from its +Z (the Ref2 plane
        normal) toward its +X; 0 keeps MCP1 and IP1 exact.
    cmc34_offset_mm : float or sequence of 3 floats
        Displacement of the CMC3 and CMC4 markers off the CMC2–CMC5 line, millimetres. A
        number moves them dorsally, along −X of their own metacarpal frames (perpendicular to
        the line); three numbers are a displacement in those frames (X volar, Y proximal,
        Z radial). Metacarpals 3 and 4 are the frames the displaced markers define, and the
        palm hangs from metacarpal 3 as always.
    axial : bool
        False holds every axial rotation of the task (``*_rotation``: CMC1 and the UJI
        wrist) at 0, for models without axial coordinates such as the OpenSim model. The
        amplitudes are still drawn, so a seed gives the same hand and the same other angles.

    Returns
    -------
    SimulatedSession
    """
    if hand not in ("right", "left"):
        raise KinematicsInputError(f"simulate: hand must be 'right' or 'left', got {hand!r}")
    if posture not in ("grasp", "reference"):
        raise KinematicsInputError(
            f"simulate: posture must be 'grasp' or 'reference', got {posture!r}"
        )
    if not (isinstance(seed, int | np.integer) and seed >= 0):
        raise KinematicsInputError(f"simulate: seed must be an integer >= 0, got {seed!r}")
    if not rate_hz > 0 or not noise_mm >= 0:
        raise KinematicsInputError(
            f"simulate: expected rate_hz > 0 and noise_mm >= 0, got {rate_hz!r}, {noise_mm!r}"
        )
    offset = np.array(cmc34_offset_mm, dtype=float)
    offset = np.array([-float(offset), 0.0, 0.0]) if offset.ndim == 0 else offset
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise KinematicsInputError(
            f"simulate: cmc34_offset_mm must be a number or 3 numbers, got {cmc34_offset_mm!r}"
        )
    n = int(round(duration_s * rate_hz))
    if n < 2:
        raise KinematicsInputError(
            f"simulate: the task needs at least 2 frames, got duration_s={duration_s!r} at "
            f"rate_hz={rate_hz!r}"
        )
    geo_rng, task_rng, noise_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3)
    )
    geo = _geometry(geo_rng, offset, float(mcp1b_angle_deg))
    amplitudes = _grasp_amplitudes(task_rng, float(cmc45_amplitude_deg))
    if not axial:
        amplitudes = {k: 0.0 if k.endswith("_rotation") else v for k, v in amplitudes.items()}
    timing = _timings(task_rng, amplitudes)
    pronation_timing = _timings(task_rng, ["pronation"])["pronation"]

    tau = np.arange(n) / (n - 1)
    angles = _zero_angles(n)
    if posture == "grasp":
        for name, a in amplitudes.items():
            angles[name] = a * _bump(tau, timing[name])
    pronation = _bump(tau, pronation_timing)

    side = "R" if hand == "right" else "L"
    noise = (noise_rng, float(noise_mm))
    frames, captures = {}, {}
    for which in ("ref1", "ref2"):
        fr, mk = _pose(
            geo, _static_angles(which, STATIC_FRAMES), _static_wrist(which, STATIC_FRAMES)
        )
        frames[which] = fr
        captures[which] = _capture(f"{which}.csv", mk, rate_hz, side, noise, omit_cmc34)
    fr, mk = _pose(geo, angles, _task_wrist(tau, pronation))
    frames["task"] = fr
    arm = _arm_outputs(tau, pronation, angles)
    task = _capture(f"{posture}.csv", mk, rate_hz, side, noise, omit_cmc34, arm)
    if hand == "left":
        frames = {c: {k: _MIRROR @ h @ _FLIP_Z for k, h in fr.items()} for c, fr in frames.items()}

    arm_columns = {
        "shoulder_plane": arm["ShoulderAngles"][:, 0],
        "shoulder_elevation": arm["ShoulderAngles"][:, 1],
        "shoulder_rotation": arm["ShoulderAngles"][:, 2],
        "elbow_flexion": arm["ElbowAngles"][:, 0],
        "pro_sup": arm["ElbowAngles"][:, 1],
        "wrist_flexion": arm["WristAngles"][:, 0],
        "wrist_deviation": arm["WristAngles"][:, 2],
    }
    true_angles = {k: arm_columns[k] for k in MOT_ARM_COLUMNS} | angles
    reference_angles = {
        w: {k: float(v[0]) for k, v in _static_angles(w, 1).items()} for w in ("ref1", "ref2")
    }
    params = {
        "seed": int(seed),
        "hand": hand,
        "posture": posture,
        "subject": SUBJECT,
        "omit_cmc34": bool(omit_cmc34),
        "noise_mm": float(noise_mm),
        "duration_s": float(duration_s),
        "rate_hz": float(rate_hz),
        "n_frames": n,
        "static_frames": STATIC_FRAMES,
        "cmc45_amplitude_deg": float(cmc45_amplitude_deg),
        "mcp1b_angle_deg": float(mcp1b_angle_deg),
        "cmc34_offset_mm": [float(v) for v in offset],
        "axial": bool(axial),
        "mirror_plane": "x = 0" if hand == "left" else None,
        "geometry": _geometry_record(geo),
        "grasp_amplitudes_deg": amplitudes if posture == "grasp" else {},
    }
    return SimulatedSession(
        ref1=captures["ref1"],
        ref2=captures["ref2"],
        task=task,
        true_angles=true_angles,
        reference_angles=reference_angles,
        segment_frames=frames,
        hand=hand,
        params=params,
    )


def _geometry_record(geo: dict[str, Any]) -> dict[str, Any]:
    def rounded(v: Any) -> Any:
        return [round(float(x), 6) for x in np.ravel(v)]

    return {
        "scale": round(geo["scale"], 6),
        "mcp_in_palm_mm": {f"MCP{f}": rounded(geo["mcp"][f]) for f in FINGERS},
        "cmc_in_palm_mm": {f"CMC{f}": rounded(geo["cmc"][f]) for f in FINGERS},
        "metacarpal_length_mm": {f"{f}": round(geo["mc_length"][f], 6) for f in FINGERS},
        "phalanx_lengths_mm": {f"{f}": rounded(geo["phalanges"][f]) for f in FINGERS},
        "thumb_lengths_mm": rounded(geo["thumb"]),
        "reference_flexion_deg": dict(_REF_FLEXION),
        "cmc1_offset_mm": rounded(geo["cmc1_ref"][:3, 3]),
        "cmc1_reference_zxy_deg": list(_CMC1_ROTATION),
        "wrist_offset_mm": rounded(geo["wrist_ref"][:3, 3]),
        "wrist_reference_zxy_deg": list(_WRIST_ROTATION),
        "mcp1b_in_thumb_metacarpal_mm": rounded(geo["mcp1b"]),
        "forearm_marker_mm": _FOREARM_MM,
        "wrist_bar_half_length_mm": _BAR_HALF_MM,
    }


def segment_frames_truth(sim: SimulatedSession, capture: str = "task") -> dict[str, np.ndarray]:
    """True lab transforms of every segment, each ``(n_frames, 4, 4)``, millimetres.

    ``capture`` is ``"task"``, ``"ref1"`` or ``"ref2"``. Names: ``wrist``,
    ``metacarpal1..5``, ``proximal1..5``, ``middle2..5``, ``distal1..5``.
    """
    if capture not in sim.segment_frames:
        raise KinematicsInputError(
            f"segment_frames_truth: capture must be one of {sorted(sim.segment_frames)}, "
            f"got {capture!r}"
        )
    return dict(sim.segment_frames[capture])


def write_session(sim: SimulatedSession, out_dir: str | Path) -> dict[str, Path]:
    """Write the session as a lab would hand it over, plus its truth.

    Files: ``ref1.csv``, ``ref2.csv`` and the task (``grasp.csv``, or ``reference.csv`` for
    the reference posture) as Vicon Nexus CSV exports (the task with a Model Outputs
    section), ``<task>_true_angles.csv`` (``frame,time,<angle columns>``, degrees) and
    ``simulation.json`` (the parameters). Returns the paths by role: ``ref1``, ``ref2``,
    ``task``, ``true_angles``, ``params``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "ref1": out / sim.ref1.source,
        "ref2": out / sim.ref2.source,
        "task": out / sim.task.source,
        "true_angles": out / f"{Path(sim.task.source).stem}_true_angles.csv",
        "params": out / "simulation.json",
    }
    for role in ("ref1", "ref2", "task"):
        write_vicon_csv(paths[role], getattr(sim, role))
    names = list(sim.true_angles)
    frames = sim.task.frames
    table = np.column_stack(
        [frames, (frames - frames[0]) / sim.task.rate_hz] + [sim.true_angles[k] for k in names]
    )
    np.savetxt(
        paths["true_angles"],
        table,
        fmt=["%d", "%.6f"] + ["%.12g"] * len(names),
        delimiter=",",
        header=",".join(["frame", "time", *names]),
        comments="",
    )
    paths["params"].write_text(json.dumps(sim.params, indent=2) + "\n")
    return paths
