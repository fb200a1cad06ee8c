"""The forward-kinematics hand behind the synthetic sessions: geometry, poses, markers.

The hand is independent of the angle-recovery code: it has its own rotations and its own
frame construction, and it builds every segment *from the angles* rather than from the
markers. :mod:`kinematics.simulate` draws its motion and turns its markers into captures.
Conventions are those of ``docs/method.md``, stated once here.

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
"""

from __future__ import annotations

from typing import Any

import numpy as np

FINGERS = (2, 3, 4, 5)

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


# --- rotations and frames --------------------------------------------------------------


def rotation(axis: int, deg: np.ndarray | float) -> np.ndarray:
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
    return rotation(2, gamma) @ rotation(0, alpha) @ rotation(1, beta)


def _trans(v: Any) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = v
    return out


def _frame(proximal: np.ndarray, distal: np.ndarray, aux: np.ndarray) -> np.ndarray:
    """The frame rule of docs/method.md, shape ``(..., 4, 4)``; used on the reference geometry."""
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


def axis_angle(axis: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """Rotations about one fixed unit axis (Rodrigues), shape ``(n, 4, 4)``."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    a = np.radians(deg)[:, None, None]
    out = np.tile(np.eye(4), (deg.shape[0], 1, 1))
    out[:, :3, :3] += np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)
    return out


# --- geometry --------------------------------------------------------------------------


def subject_geometry(rng: np.random.Generator, cmc34_offset: np.ndarray, mcp1b_angle_deg: float):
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


def geometry_record(geo: dict[str, Any]) -> dict[str, Any]:
    """The geometry as ``simulation.json`` records it, JSON-ready (mm and degrees)."""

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


# --- forward kinematics ----------------------------------------------------------------


def pose(geo: dict[str, Any], ang: dict[str, np.ndarray], wrist: np.ndarray):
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
            fr["metacarpal3"] @ (np.linalg.inv(pm[3]) @ pm[f]) @ rotation(2, ang[f"cmc{f}_flexion"])
        )
    m: dict[str, np.ndarray] = {}
    for f in FINGERS:
        lp, lm, ld = geo["phalanges"][f]
        fr[f"proximal{f}"] = (
            fr[f"metacarpal{f}"]
            @ _trans([0.0, -geo["mc_length"][f], 0.0])
            @ rotation(2, _REF_FLEXION["mcp"] + ang[f"mcp{f}_flexion"])
            @ rotation(0, ang[f"mcp{f}_abduction"])
        )
        fr[f"middle{f}"] = (
            fr[f"proximal{f}"]
            @ _trans([0.0, -lp, 0.0])
            @ rotation(2, _REF_FLEXION["pip"] + ang[f"pip{f}_flexion"])
        )
        fr[f"distal{f}"] = (
            fr[f"middle{f}"]
            @ _trans([0.0, -lm, 0.0])
            @ rotation(2, _REF_FLEXION["dip"] + ang[f"dip{f}_flexion"])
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
        @ rotation(2, _REF_FLEXION["mcp1"] + ang["mcp1_flexion"])
        @ rotation(0, ang["mcp1_abduction"])
    )
    fr["distal1"] = (
        fr["proximal1"]
        @ _trans([0.0, -l2, 0.0])
        @ rotation(2, _REF_FLEXION["ip1"] + ang["ip1_flexion"])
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
