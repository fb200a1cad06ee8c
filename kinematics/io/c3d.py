"""C3D files, read with ezc3d, or with the ``c3d`` package where ezc3d declines.

Before either reader sees a file, :func:`kinematics.io.c3d_layout.read_layout` checks its
header and parameter section against the file's length (a damaged header would otherwise
make a reader allocate gigabytes), and decodes the parameters. What is taken from them:

- rate ``POINT:RATE`` (else the header's); frame numbers from the header's first frame,
  counted from 1 as the header stores it and as Nexus numbers frames in its CSV export;
- ``POINT:UNITS`` in any spelling real files use: ``mm``, ``cm``, ``m``, ``mete`` (an old
  four-character "meters"), ``meters``, upper case or padded; converted to mm. A file without
  ``POINT:UNITS`` is taken as mm;
- labels ``POINT:LABELS`` (then ``LABELS2``, ``LABELS3``... for files of more than 255
  points), kept as they are: with ``SUBJECTS:USES_PREFIXES = 1`` they read
  ``Subject:NAME`` and the subject is split off as everywhere else.

The point data come from ezc3d. ezc3d declines files written on MIPS (SGI) machines and
files whose parameters are of another type than the standard says (Phoenix's
``ANALOG:OFFSET`` stored as floats); the pure-Python ``c3d`` package reads those, so they
are read with it. Both give the same coordinates; a sample is missing (NaN) where its
residual is negative or its three coordinates are 0.

Vicon stores model outputs as points too. Labels listed in ``POINT:ANGLES``, ``FORCES``,
``MOMENTS``, ``POWERS``, ``SCALARS``, ``REACTIONS`` (and any other group named in
``POINT:TYPE_GROUPS``) are therefore not markers. Angles become model outputs in degrees,
modelled markers (``POINT:MODELED_MARKERS``, e.g. the centre of mass) model outputs in mm;
forces, moments, powers and scalars are left out, as their units in the file (``N``,
``Nmm``) do not say how Nexus normalised them.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np

from kinematics.capture import Capture, Channel
from kinematics.errors import KinematicsInputError
from kinematics.io._common import PathLike, channel, length_unit, source_name, unit_scale
from kinematics.io.c3d_layout import C3DLayout, read_layout

__all__ = ["read_c3d", "READERS"]

_OUTPUT_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")
#: The point readers, in the order they are tried.
READERS = ("ezc3d", "c3d")
#: What ezc3d says when it declines a file that the c3d package reads.
#: Parameters ezc3d reads as integers, whatever type the file stores them in.
_INTEGERS = ("POINT:USED", "POINT:DATA_START", "ANALOG:USED", "ANALOG:OFFSET")
_DECLINED = (
    "processor type not supported",
    "parameter is not an",
    "format is not standard",
    "bad_alloc",  # in a bounded process, where BKIN files make ezc3d ask for 12 GB
)


def read_c3d(path: PathLike, *, name: str | None = None, reader: str | None = None) -> Capture:
    """Read the points of a C3D file.

    Parameters
    ----------
    path : str or path-like
        The file.
    name : str, optional
        File name to use in messages instead of the path's.
    reader : {"ezc3d", "c3d"}, optional
        Read the points with this reader only; by default ezc3d, then the ``c3d`` package
        where ezc3d declines the file.

    Returns
    -------
    Capture
        Markers in millimetres, values (n_frames, 3); angle outputs in degrees and modelled
        markers in millimetres as model outputs.

    Raises
    ------
    KinematicsInputError
        A damaged file (said in one line, with what to do), or point units that are not a
        length.
    """
    source = source_name(path, name)
    layout = read_layout(path, name=name)
    point = layout.parameters.get("POINT", {})
    units_text = layout.text("POINT", "UNITS") or "mm"
    units = length_unit(units_text)
    if units is None:
        raise KinematicsInputError(
            f"{source}: POINT:UNITS must be a length (mm, cm or m), found {units_text!r}"
        )
    scale = unit_scale(units) or 1.0
    rate = _number(point.get("RATE"), layout.header_rate)
    if not rate > 0:
        raise KinematicsInputError(f"{source}: expected a positive POINT:RATE, found {rate:g}")
    xyz, residuals = _read_points(path, source, layout, reader)
    n_frames, n_points = xyz.shape[0], xyz.shape[1]
    missing = np.all(xyz == 0.0, axis=2) | (residuals < 0)
    xyz[missing] = np.nan
    first = layout.first_frame
    frames = np.arange(first, first + n_frames, dtype=np.int64)

    labels = _labels(point, n_points)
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
        units=units,
        markers=tuple(markers),
        model_outputs=tuple(outputs),
    )


def _refuse(source: str, what: str) -> KinematicsInputError:
    return KinematicsInputError(
        f"{source}: not a readable C3D file: {what}; re-export the trial as C3D from the "
        "capture software"
    )


def _read_points(
    path: PathLike, source: str, layout: C3DLayout, reader: str | None
) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates (n_frames, n_points, 3) float64 in file units and residuals (n_frames,
    n_points), read by ``reader`` or by ezc3d then the ``c3d`` package."""
    if reader not in (None, *READERS):
        raise ValueError(f"reader {reader!r}: expected one of {', '.join(READERS)}")
    if reader is None and _ezc3d_declines(layout):
        reader = "c3d"
    if reader != "c3d":
        try:
            return _ezc3d_points(path)
        except MemoryError:
            raise
        except Exception as exc:  # ezc3d raises bare RuntimeErrors (and others) on bad files
            declined = any(d in str(exc).lower() for d in _DECLINED)
            if reader == "ezc3d" or not declined:
                raise _refuse(source, _reason(exc, layout)) from None
    try:
        return _package_points(path, layout)
    except MemoryError:
        raise
    except Exception as exc:  # the c3d package raises ValueError, struct.error, ...
        raise _refuse(source, _reason(exc, layout)) from None


def _ezc3d_declines(layout: C3DLayout) -> bool:
    """Files ezc3d refuses, or misreads into gigabytes of buffers (BKIN's ``ANALOG:USED``
    stored as a float): those written on MIPS machines and those whose counts or offsets
    are not stored as integers."""
    if layout.processor.startswith("MIPS"):
        return True
    return any(layout.types.get(key, 2) == 4 for key in _INTEGERS)


def _reason(exc: Exception, layout: C3DLayout) -> str:
    """The readers' complaint, said in terms of the file."""
    text = str(exc).lower()
    if "scale" in text:
        return "its header and its POINT:SCALE parameter give different scales"
    if "processor" in text:
        return f"it was written on a {layout.processor} machine, which no reader here handles"
    if "parameter" in text or "group" in text:
        return "its parameter section is damaged"
    return "no C3D reader here can make sense of its parameters and data"


def _ezc3d_points(path: PathLike) -> tuple[np.ndarray, np.ndarray]:
    import ezc3d

    c3d = ezc3d.c3d(str(path))
    points = c3d["data"]["points"]  # (4, n_points, n_frames)
    xyz = np.transpose(points[:3], (2, 1, 0)).astype(np.float64)
    residuals = c3d["data"]["meta_points"].get("residuals")
    if residuals is None or not residuals.size:
        return xyz, np.zeros(xyz.shape[:2])
    return xyz, np.asarray(residuals[0].T, dtype=np.float64)


def _package_points(path: PathLike, layout: C3DLayout) -> tuple[np.ndarray, np.ndarray]:
    import c3d

    with open(path, "rb") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # it warns, rather than fails, on short data
        reader = c3d.Reader(f)
        frames = [p for _, p, _ in reader.read_frames(analog_transform=False)]
    if len(frames) != layout.n_frames:
        raise ValueError(f"data: {len(frames)} of {layout.n_frames} frames")
    data = np.stack(frames) if frames else np.zeros((0, layout.n_points, 5))
    return data[:, :, :3].astype(np.float64), data[:, :, 3].astype(np.float64)


def _number(value: object, default: float) -> float:
    if isinstance(value, list):
        return float(value[0]) if value else default
    return float(value) if isinstance(value, float) else default


def _strings(value: object) -> list[str]:
    if isinstance(value, list):
        return [str(s).strip(" \0") for s in value]
    return [value.strip(" \0")] if isinstance(value, str) and value.strip(" \0") else []


def _labels(point: Mapping[str, object], n_points: int) -> list[str]:
    labels: list[str] = []
    for key in ["LABELS"] + [f"LABELS{i}" for i in range(2, 10)]:
        labels += _strings(point.get(key))
    labels += [f"point{i + 1}" for i in range(len(labels), n_points)]
    return labels[:n_points]


def _output_groups(point: Mapping[str, object]) -> dict[str, set[str]]:
    """Labels of each model-output group present in the POINT parameters."""
    names = set(_OUTPUT_GROUPS) | {"MODELED_MARKERS"}
    names |= {g.upper() for g in _strings(point.get("TYPE_GROUPS"))}
    groups = {}
    for g in names:
        labels = set(_strings(point.get(g)))
        if labels:
            groups[g] = labels
    return groups
