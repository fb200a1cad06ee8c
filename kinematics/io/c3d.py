"""C3D files, read with ezc3d.

What is taken from the file:

- rate ``POINT:RATE``; frame numbers from the header's first frame, counted from 1 as the
  header stores it and as Nexus numbers frames in its CSV export (ezc3d reports it from 0);
- ``POINT:UNITS`` ``mm`` or ``m`` (converted to mm);
- labels ``POINT:LABELS`` (then ``LABELS2``, ``LABELS3``... for files of more than 255
  points), kept as they are: with ``SUBJECTS:USES_PREFIXES = 1`` they read
  ``Subject:NAME`` and the subject is split off as everywhere else;
- a sample is missing (NaN) where its residual is negative or its three coordinates are 0.

Vicon stores model outputs as points too. Labels listed in ``POINT:ANGLES``, ``FORCES``,
``MOMENTS``, ``POWERS``, ``SCALARS``, ``REACTIONS`` (and any other group named in
``POINT:TYPE_GROUPS``) are therefore not markers. Angles become model outputs in degrees,
modelled markers (``POINT:MODELED_MARKERS``, e.g. the centre of mass) model outputs in mm;
forces, moments, powers and scalars are left out, as their units in the file (``N``,
``Nmm``) do not say how Nexus normalised them.
"""

from __future__ import annotations

import numpy as np

from kinematics.capture import Capture, Channel
from kinematics.errors import KinematicsInputError
from kinematics.io._common import PathLike, channel, read_head, source_name, unit_scale

__all__ = ["read_c3d"]

_OUTPUT_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")


def read_c3d(path: PathLike, *, name: str | None = None) -> Capture:
    """Read the points of a C3D file.

    Parameters
    ----------
    path : str or path-like
        The file.
    name : str, optional
        File name to use in messages instead of the path's.

    Returns
    -------
    Capture
        Markers in millimetres, values (n_frames, 3); angle outputs in degrees and modelled
        markers in millimetres as model outputs.

    Raises
    ------
    KinematicsInputError
        A file ezc3d cannot read, or point units other than mm or m.
    """
    import ezc3d

    source = source_name(path, name)
    head = read_head(path, source, 512)
    if len(head) < 512 or head[1] != 0x50:  # byte 2 of every C3D file is 0x50
        raise KinematicsInputError(f"{source}: expected a C3D file, found other data")
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises bare RuntimeErrors on damaged files
        raise KinematicsInputError(f"{source}: cannot read the C3D file ({exc})") from None
    params = c3d["parameters"]
    point = params["POINT"]
    rate = float(np.ravel(_value(point, "RATE", [c3d["header"]["points"]["frame_rate"]]))[0])
    units = str(_value(point, "UNITS", ["mm"])[0]).strip()
    scale = unit_scale(units) if units.lower() in ("mm", "m") else None
    if scale is None:
        raise KinematicsInputError(f"{source}: POINT:UNITS must be mm or m, found {units!r}")
    points = c3d["data"]["points"]  # (4, n_points, n_frames)
    n_points, n_frames = points.shape[1], points.shape[2]
    labels = _labels(point, n_points)
    xyz = np.transpose(points[:3], (2, 1, 0)).astype(np.float64)  # (n_frames, n_points, 3)
    residuals = c3d["data"]["meta_points"].get("residuals")
    missing = np.all(xyz == 0.0, axis=2)
    if residuals is not None and residuals.size:
        missing |= residuals[0].T < 0
    xyz[missing] = np.nan
    first = int(c3d["header"]["points"]["first_frame"]) + 1
    frames = np.arange(first, first + n_frames, dtype=np.int64)

    groups = _output_groups(point)
    angles = groups.pop("ANGLES", set())
    modelled = groups.pop("MODELED_MARKERS", set())
    left_out = set().union(*groups.values()) if groups else set()
    markers: list[Channel] = []
    outputs: list[Channel] = []
    for i, label in enumerate(labels):
        keys = {label, label.partition(":")[2] or label}
        if keys & angles:
            outputs.append(channel(label, "deg", xyz[:, i].copy()))
        elif keys & modelled:
            outputs.append(channel(label, "mm", xyz[:, i] * scale))
        elif not keys & left_out:
            markers.append(channel(label, "mm", xyz[:, i] * scale))
    return Capture(
        source=source,
        format="c3d",
        rate_hz=rate,
        frames=frames,
        units=units.lower(),
        markers=tuple(markers),
        model_outputs=tuple(outputs),
    )


def _value(group: dict, key: str, default: list) -> list:  # type: ignore[type-arg]
    entry = group.get(key)
    if entry is None:
        return default
    value = entry["value"]
    return list(value) if len(value) else default


def _labels(point: dict, n_points: int) -> list[str]:  # type: ignore[type-arg]
    labels: list[str] = []
    for key in ["LABELS"] + [f"LABELS{i}" for i in range(2, 10)]:
        labels += [str(s).strip() for s in _value(point, key, [])]
    labels += [f"point{i + 1}" for i in range(len(labels), n_points)]
    return labels[:n_points]


def _output_groups(point: dict) -> dict[str, set[str]]:  # type: ignore[type-arg]
    """Labels of each model-output group present in the POINT parameters."""
    names = set(_OUTPUT_GROUPS) | {"MODELED_MARKERS"}
    names |= {str(g).strip().upper() for g in _value(point, "TYPE_GROUPS", [])}
    groups = {}
    for g in names:
        labels = {str(s).strip() for s in _value(point, g, [])}
        if labels and g in point:
            groups[g] = labels
    return groups
