"""Segment frames (local coordinate systems) of the UJI-Hand model.

Every segment follows one pattern (HAND_MODEL.md §3), for markers at its proximal and
distal ends::

    Y = unit(P_proximal - P_distal)     long axis, pointing proximally
    X = unit(Y x aux)                   aux: an auxiliary vector
    Z = X x Y
    origin = the proximal marker

For a right hand this gives X volar, Y proximal, Z radial. Left hands are mirrored into a
right hand before frames are built (:func:`mirror`). :func:`segment_axes` builds every
segment's axes for all frames of a capture at once; origins are the markers of
:data:`ORIGIN_MARKERS`, and :func:`homogeneous` joins axes and origin into a transform.

The thumb metacarpal and proximal phalanx use the plane normal of the Ref2 thumb as aux in
Ref2. Every capture builds them on MCP1B - MCP1A turned about the frame's own Y axis by the
constant angle psi measured in Ref2 (:class:`ThumbCalibration`), which in Ref2 gives back
the plane-normal frames exactly.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from kinematics.errors import KinematicsInputError

Points = Mapping[str, np.ndarray]

#: Segments whose aux vector is a difference of two markers: name -> (proximal, distal,
#: aux head, aux tail). The MCP-to-MCP aux vectors point radially (HAND_MODEL.md §3).
VECTOR_AUX_SEGMENTS: dict[str, tuple[str, str, str, str]] = {
    "wrist": ("WRC", "FRA", "WRA", "WRB"),  # origin WRC, Y = FRA - WRC (see _wrist_y)
    "metacarpal2": ("CMC2", "MCP2", "MCP2", "MCP3"),
    "metacarpal3": ("CMC3", "MCP3", "MCP2", "MCP4"),
    "metacarpal4": ("CMC4", "MCP4", "MCP3", "MCP5"),
    "metacarpal5": ("CMC5", "MCP5", "MCP4", "MCP5"),
    "proximal2": ("MCP2", "PIP2", "MCP2", "MCP3"),
    "proximal3": ("MCP3", "PIP3", "MCP2", "MCP4"),
    "proximal4": ("MCP4", "PIP4", "MCP3", "MCP5"),
    "proximal5": ("MCP5", "PIP5", "MCP4", "MCP5"),
}
#: Thumb segments whose aux comes from MCP1B (or the Ref2 plane normal).
THUMB_SEGMENTS: dict[str, tuple[str, str]] = {
    "metacarpal1": ("CMC1", "MCP1A"),
    "proximal1": ("MCP1A", "IP1"),
}
#: Segments whose aux is the Z axis of another segment: name -> (proximal, distal, segment).
Z_AUX_SEGMENTS: dict[str, tuple[str, str, str]] = {
    **{f"middle{f}": (f"PIP{f}", f"DIP{f}", f"proximal{f}") for f in range(2, 6)},
    **{f"distal{f}": (f"DIP{f}", f"FT{f}", f"proximal{f}") for f in range(2, 6)},
    "distal1": ("IP1", "FT1", "proximal1"),
}
SEGMENTS: tuple[str, ...] = (
    *VECTOR_AUX_SEGMENTS,
    *THUMB_SEGMENTS,
    *Z_AUX_SEGMENTS,
)


def _markers_of(segment: str) -> tuple[str, ...]:
    if segment in VECTOR_AUX_SEGMENTS:
        return tuple(dict.fromkeys(VECTOR_AUX_SEGMENTS[segment]))
    if segment in THUMB_SEGMENTS:
        return (*THUMB_SEGMENTS[segment], "MCP1B")
    prox, dist, parent = Z_AUX_SEGMENTS[segment]
    return tuple(dict.fromkeys((prox, dist, *_markers_of(parent))))


#: The markers each segment frame depends on (for fill flags and missing data).
SEGMENT_MARKERS: dict[str, tuple[str, ...]] = {s: _markers_of(s) for s in SEGMENTS}


def mirror(points: Points) -> dict[str, np.ndarray]:
    """Reflect every marker through the lab plane y = 0 (a left hand becomes a right one)."""
    flip = np.array([1.0, -1.0, 1.0])
    return {name: p * flip for name, p in points.items()}


def _unit(v: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # Written out: np.cross is several times slower on (n, k, 3) arrays.
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def axes_from(y_direction: np.ndarray, aux: np.ndarray) -> np.ndarray:
    """Rotation matrices from a long-axis direction and an auxiliary vector.

    Parameters
    ----------
    y_direction : ndarray, shape (..., 3)
        P_proximal - P_distal (need not be unit).
    aux : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Columns X = unit(Y x aux), Y = unit(y_direction), Z = X x Y. NaN where an input is
        NaN or aux is parallel to Y.
    """
    y = _unit(y_direction)
    x = _unit(_cross(y, aux))
    z = _cross(x, y)
    return np.stack((x, y, z), axis=-1)


@dataclass(frozen=True)
class ThumbCalibration:
    """What Ref2 tells about the thumb frames.

    Attributes
    ----------
    normal : ndarray, shape (3,)
        Unit normal of the least-squares plane through CMC1, MCP1A, IP1, FT1 in Ref2,
        oriented so that the Ref2 curl counts as flexion.
    psi : dict
        For "metacarpal1" and "proximal1": the angle (radians) about the frame's Y axis
        from the MCP1B-built frame to the normal-built frame in Ref2.
    planarity : float
        Second over first singular value of the centred thumb markers (0 = collinear).
    curl_deg : float
        Angle between MCP1A - CMC1 and FT1 - IP1 in Ref2: how curled the thumb is, which
        decides the orientation of the normal.
    """

    normal: np.ndarray
    psi: dict[str, float]
    planarity: float
    curl_deg: float = 0.0


#: Ratio of singular values under which the Ref2 thumb markers count as collinear.
MIN_THUMB_PLANARITY = 0.05
#: Least Ref2 thumb curl (degrees between the metacarpal and distal phalanx directions). A
#: straighter thumb leaves the sign of the plane normal, hence of every thumb angle, to noise.
MIN_THUMB_CURL_DEG = 10.0


def calibrate_thumb(pose: Mapping[str, np.ndarray], *, source: str = "Ref2") -> ThumbCalibration:
    """Fit the thumb plane of a Ref2 pose and measure the MCP1B offset angles.

    Parameters
    ----------
    pose : mapping of str to ndarray, shape (3,)
        The Ref2 static pose (right-hand space), millimetres.
    """
    names = ("CMC1", "MCP1A", "IP1", "FT1")
    pts = np.stack([pose[n] for n in names])
    centred = pts - pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred)
    planarity = float(sv[1] / sv[0]) if sv[0] > 0 else 0.0
    if not np.isfinite(planarity) or planarity < MIN_THUMB_PLANARITY:
        raise KinematicsInputError(
            f"{source}: the thumb markers CMC1, MCP1A, IP1, FT1 are nearly collinear "
            f"(planarity {planarity:.3f}, expected at least {MIN_THUMB_PLANARITY}): Ref2 needs "
            "the thumb slightly curled in one plane"
        )
    normal = vt[2]
    u = _unit(pose["MCP1A"] - pose["CMC1"])
    v = _unit(pose["FT1"] - pose["IP1"])
    curl = np.cross(u, v)
    curl_deg = float(np.degrees(np.arctan2(np.linalg.norm(curl), u @ v)))
    if not curl_deg >= MIN_THUMB_CURL_DEG:
        raise KinematicsInputError(
            f"{source}: the thumb is not curled (MCP1A-CMC1 and FT1-IP1 are {curl_deg:.1f} "
            f"degrees apart, expected at least {MIN_THUMB_CURL_DEG:g}): Ref2 needs the thumb "
            "slightly curled in one plane, or the direction of flexion is undefined"
        )
    if normal @ curl < 0:
        normal = -normal
    psi: dict[str, float] = {}
    b_aux = pose["MCP1B"] - pose["MCP1A"]
    for segment, (prox, dist) in THUMB_SEGMENTS.items():
        y = pose[prox] - pose[dist]
        by_normal = axes_from(y, normal)
        by_b = axes_from(y, b_aux)
        if not np.all(np.isfinite(by_b)):
            raise KinematicsInputError(
                f"{source}: marker MCP1B lies on the line {prox}-{dist}; expected it off the "
                "thumb's bone line"
            )
        # Angle about the shared Y axis from the MCP1B-built X to the normal-built X.
        psi[segment] = float(
            np.arctan2(-(by_normal[:, 0] @ by_b[:, 2]), by_normal[:, 0] @ by_b[:, 0])
        )
    return ThumbCalibration(normal=normal, psi=psi, planarity=planarity, curl_deg=curl_deg)


#: The marker at each segment's origin (its proximal marker).
ORIGIN_MARKERS: dict[str, str] = {
    **{s: spec[0] for s, spec in VECTOR_AUX_SEGMENTS.items()},
    **{s: spec[0] for s, spec in THUMB_SEGMENTS.items()},
    **{s: spec[0] for s, spec in Z_AUX_SEGMENTS.items()},
}


def homogeneous(rotation: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """``[R origin; 0 0 0 1]`` transforms, shape ``(..., 4, 4)``."""
    out = np.zeros(rotation.shape[:-2] + (4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = origin
    out[..., 3, 3] = 1.0
    return out


# --- The batched kernel used for task captures -------------------------------------------
# Inside the kernel vectors are laid out component-first, (3, k, n_frames): every arithmetic
# step then runs over long contiguous rows, several times faster than on (n_frames, k, 3)
# arrays whose components interleave. The public functions above stay time-first.


def _cross_c(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= a[1] * b[0]
    return out


def _normalise_c(v: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        v /= np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return v


def _axes_c(y_dir: np.ndarray, aux: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Fill ``out`` (3 axes, 3 components, k, n) from y directions and aux vectors."""
    _normalise_c(_cross_c(y_dir, aux, out[0]))
    out[1] = y_dir
    _normalise_c(out[1])
    _cross_c(out[0], out[1], out[2])
    return out


# Segment order inside the kernel: SEGMENTS lists the marker-vector segments, then the thumb
# ones, then those whose aux is another segment's Z, so each group is one slice of the output.
_N_VEC, _N_THUMB = len(VECTOR_AUX_SEGMENTS), len(THUMB_SEGMENTS)
_Z_PARENT = [SEGMENTS.index(parent) for _, _, parent in Z_AUX_SEGMENTS.values()]


def segment_axes(points: Points, thumb: ThumbCalibration) -> np.ndarray:
    """Axes of every segment of a task capture, component-first.

    Parameters
    ----------
    points : mapping of str to ndarray, shape (n_frames, 3)
        Canonical markers in right-hand space, millimetres.
    thumb : ThumbCalibration
        Thumb frames use MCP1B turned by the calibrated psi.

    Returns
    -------
    ndarray, shape (3, 3, n_segments, n_frames)
        ``axes[a, c, s, t]`` is component c of axis a (0 X, 1 Y, 2 Z) of segment
        ``SEGMENTS[s]`` at frame t.
    """
    order = list(dict.fromkeys(m for s in SEGMENTS for m in SEGMENT_MARKERS[s]))
    where = {m: i for i, m in enumerate(order)}
    n = len(next(iter(points.values())))
    p = np.empty((3, len(order), n))
    for i, m in enumerate(order):
        p[:, i, :] = points[m].T

    def take(names: list[str]) -> np.ndarray:
        return p[:, [where[m] for m in names]]

    out = np.empty((3, 3, len(SEGMENTS), n))
    vec = list(VECTOR_AUX_SEGMENTS.values())
    y_dir = take([s[0] for s in vec]) - take([s[1] for s in vec])
    y_dir[:, 0] *= -1.0  # wrist: Y = FRA - WRC, FRA being the proximal marker
    _axes_c(y_dir, take([s[2] for s in vec]) - take([s[3] for s in vec]), out[:, :, :_N_VEC])

    th = list(THUMB_SEGMENTS.values())
    aux = (p[:, where["MCP1B"]] - p[:, where["MCP1A"]])[:, None, :]
    thumb_axes = out[:, :, _N_VEC : _N_VEC + _N_THUMB]
    _axes_c(take([s[0] for s in th]) - take([s[1] for s in th]), aux, thumb_axes)
    psi = np.array([thumb.psi[s] for s in THUMB_SEGMENTS])[None, :, None]
    c, s_ = np.cos(psi), np.sin(psi)
    x, z = thumb_axes[0].copy(), thumb_axes[2].copy()
    thumb_axes[0] = c * x - s_ * z
    thumb_axes[2] = s_ * x + c * z

    zs = list(Z_AUX_SEGMENTS.values())
    z_aux = out[2][:, _Z_PARENT]
    y_dir = take([s[0] for s in zs]) - take([s[1] for s in zs])
    _axes_c(y_dir, z_aux, out[:, :, _N_VEC + _N_THUMB :])
    return out
