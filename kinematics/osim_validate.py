"""Proof by OpenSim itself that ``model.osim`` plays the ``.mot`` files onto the ``.trc``.

The ``opensim`` package (an optional extra) is imported only here and in
:mod:`kinematics.osim_ik_check`. A task's ``.mot`` is checked column by column against the
model's coordinates, every frame's coordinates are set, and OpenSim gives the model markers
in ground. Those are compared with the measured markers of the task's ``.trc``, read with
OpenSim's own TRC reader (the one the OpenSim application uses), in two ways:

- *in the lab*, as they are: the ``.mot`` carries the thorax placement
  (:mod:`kinematics.osim_place`), so every model marker, forearm and hand, should lie on its
  measured marker. This is the figure held to the threshold.
- *in the hand*: each frame, the model's hand markers are moved by the rigid best fit
  (Kabsch) of its palm markers (CMC2, MCP2, MCP3, and CMC3 when measured) onto the measured
  ones, which leaves out the placement and the wrist: how well the hand coordinates alone
  reproduce the hand.

The figures are the RMS over every marker and frame, the worst frame's RMS and the worst
single distance, in millimetres. :mod:`kinematics.validate_opensim` says what they mean.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from kinematics.errors import KinematicsInputError
from kinematics.markers import WRIST

PALM_MARKERS: tuple[str, ...] = ("CMC2", "MCP2", "MCP3", "CMC3")
WRIST_NAMES = frozenset(side + m for side in "RL" for m in WRIST)
MISSING_MESSAGE = "the opensim package is not installed; pip install 'ujihand[opensim]'"


def import_opensim() -> ModuleType:
    try:
        import opensim
    except ImportError as exc:
        raise KinematicsInputError(MISSING_MESSAGE) from exc
    opensim.Logger.removeFileSink()  # else OpenSim writes opensim.log into the working folder
    return opensim


def load_model(path: str | Path) -> Any:
    """An initialised ``opensim.Model`` (raises KinematicsInputError if OpenSim refuses it)."""
    osim = import_opensim()
    try:
        model = osim.Model(str(path))
        model.initSystem()
    except RuntimeError as exc:
        raise KinematicsInputError(
            f"{Path(path).name}: OpenSim cannot load the model ({exc})"
        ) from exc
    return model


def play(
    model: Any, columns: Sequence[str], values: np.ndarray, *, in_degrees: bool = True
) -> dict[str, np.ndarray]:
    """Model marker positions in ground for every frame, through OpenSim's kinematics.

    Parameters
    ----------
    model : opensim.Model
        As :func:`load_model` returns it.
    columns : sequence of str
        Coordinate names; coordinates not named stay at 0.
    values : ndarray, shape (n_frames, n_columns)
        Coordinate values, degrees (``in_degrees``) or radians for rotational coordinates.
        A frame with a NaN value gives NaN marker positions.

    Returns
    -------
    dict of str to ndarray, shape (n_frames, 3)
        Millimetres, by marker name.
    """
    osim = import_opensim()
    coords = model.getCoordinateSet()
    unknown = [c for c in columns if not coords.contains(c)]
    if unknown:
        raise KinematicsInputError(
            f"columns {', '.join(unknown)} are not coordinates of model {model.getName()}"
        )
    rotational = osim.Coordinate.Rotational
    scale = np.array(
        [
            np.pi / 180.0 if in_degrees and coords.get(c).getMotionType() == rotational else 1.0
            for c in columns
        ]
    )
    q = np.asarray(values, dtype=float) * scale
    state = model.initSystem()
    handles = [coords.get(c) for c in columns]
    marker_set = model.getMarkerSet()
    markers = [marker_set.get(i) for i in range(marker_set.getSize())]
    out = np.full((q.shape[0], len(markers), 3), np.nan)
    valid = np.all(np.isfinite(q), axis=1)
    # OpenSim's API takes one state at a time: this loop over frames is the price of
    # asking OpenSim itself rather than re-implementing its kinematics.
    for t in np.flatnonzero(valid):
        for handle, value in zip(handles, q[t], strict=True):
            handle.setValue(state, float(value), False)
        model.realizePosition(state)
        for k, marker in enumerate(markers):
            out[t, k] = marker.getLocationInGround(state).to_numpy()
    return {m.getName(): out[:, k] * 1000.0 for k, m in enumerate(markers)}


@dataclass(frozen=True)
class MarkerFit:
    """Distances between model and measured markers after the per-frame palm fit.

    Attributes
    ----------
    markers : tuple of str
        Marker names, the columns of ``distance_mm``.
    distance_mm : ndarray, shape (n_frames, n_markers)
        NaN where a marker (or the palm fit) is missing in a frame.
    """

    markers: tuple[str, ...]
    distance_mm: np.ndarray

    def _finite(self) -> np.ndarray:
        return self.distance_mm[np.isfinite(self.distance_mm)]

    @property
    def rms_mm(self) -> float:
        d = self._finite()
        return float(np.sqrt(np.mean(d * d))) if d.size else float("nan")

    @property
    def frame_rms_mm(self) -> np.ndarray:
        """RMS over markers of every frame, shape (n_frames,); NaN for an empty frame."""
        d = self.distance_mm
        count = np.isfinite(d).sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.sqrt(np.nansum(d * d, axis=1) / count)

    @property
    def worst(self) -> tuple[float, str, int]:
        """(distance mm, marker, frame index) of the largest difference."""
        d = np.where(np.isfinite(self.distance_mm), self.distance_mm, -1.0)
        if d.size == 0 or d.max() < 0:
            return float("nan"), "", -1
        t, k = np.unravel_index(int(np.argmax(d)), d.shape)
        return float(d[t, k]), self.markers[k], int(t)


def _kabsch(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame rotation (n, 3, 3) and translation (n, 3) taking source (n, k, 3) to target."""
    cs, ct = source.mean(axis=1), target.mean(axis=1)
    h = np.einsum("nki,nkj->nij", source - cs[:, None], target - ct[:, None])
    bad = ~np.all(np.isfinite(h), axis=(1, 2))
    h[bad] = np.eye(3)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.transpose(0, 2, 1) @ u.transpose(0, 2, 1)))
    fix = np.ones((len(h), 3))
    fix[:, 2] = d
    r = vt.transpose(0, 2, 1) @ (fix[:, :, None] * u.transpose(0, 2, 1))
    r[bad] = np.nan
    return r, ct - np.einsum("nij,nj->ni", r, cs)


def compare_in_hand(
    model: Mapping[str, np.ndarray],
    measured: Mapping[str, np.ndarray],
    *,
    names: Sequence[str] | None = None,
) -> MarkerFit:
    """Model-to-measured distances after the per-frame rigid fit of the palm markers.

    Parameters
    ----------
    model, measured : mapping of str to ndarray, shape (n_frames, 3)
        Marker positions, millimetres, any frame of reference each.
    names : sequence of str, optional
        Markers to compare (default: every marker both hold).
    """
    palm = [p for p in PALM_MARKERS if p in model and p in measured]
    if len(palm) < 3:
        raise KinematicsInputError(
            f"palm fit: expected at least 3 of {', '.join(PALM_MARKERS)} in both the model and "
            f"the measured markers; found {', '.join(palm) or 'none'}"
        )
    chosen = tuple(n for n in (names or model) if n in model and n in measured)
    r, t = _kabsch(
        np.stack([model[p] for p in palm], axis=1), np.stack([measured[p] for p in palm], axis=1)
    )
    m = np.stack([model[n] for n in chosen], axis=1)
    fitted = np.einsum("nij,nkj->nki", r, m) + t[:, None]
    diff = fitted - np.stack([measured[n] for n in chosen], axis=1)
    return MarkerFit(markers=chosen, distance_mm=np.linalg.norm(diff, axis=-1))


def read_mot(path: Path) -> tuple[tuple[str, ...], np.ndarray, bool]:
    """Columns (without time), values (n_frames, n_columns) and inDegrees, via OpenSim."""
    osim = import_opensim()
    try:
        table = osim.TimeSeriesTable(str(path))
    except RuntimeError as exc:
        raise KinematicsInputError(
            f"{path.name}: OpenSim cannot read it as a .mot ({exc})"
        ) from exc
    labels = tuple(table.getColumnLabels())
    degrees = True
    if table.hasTableMetaDataKey("inDegrees"):
        degrees = table.getTableMetaDataAsString("inDegrees").strip().lower() == "yes"
    values = table.getMatrix().to_numpy().reshape(table.getNumRows(), len(labels))
    return labels, values, degrees


def read_trc(path: Path) -> dict[str, np.ndarray]:
    """Markers of a .trc in millimetres, (n_frames, 3) each, via OpenSim's TRC reader."""
    osim = import_opensim()
    try:
        table = osim.TimeSeriesTableVec3(str(path))
    except RuntimeError as exc:
        raise KinematicsInputError(
            f"{path.name}: OpenSim cannot read it as a .trc ({exc})"
        ) from exc
    units = table.getTableMetaDataAsString("Units").strip().lower()
    scale = {"mm": 1.0, "cm": 10.0, "m": 1000.0}.get(units)
    if scale is None:
        raise KinematicsInputError(f"{path.name}: units {units!r}; expected mm, cm or m")
    flat = table.flatten()
    values = flat.getMatrix().to_numpy().reshape(flat.getNumRows(), -1, 3) * scale
    return {label: values[:, k] for k, label in enumerate(table.getColumnLabels())}


@dataclass(frozen=True)
class TaskCheck:
    """What validate-opensim found for one task."""

    name: str
    n_frames: int
    lab: MarkerFit
    hand: MarkerFit
    unused_coordinates: tuple[str, ...]
    columns: tuple[str, ...]
    values: np.ndarray

    def line(self) -> str:
        worst, marker, frame = self.lab.worst
        return (
            f"{self.name}: {self.n_frames} frames, {len(self.lab.markers)} markers, in the lab: "
            f"RMS {self.lab.rms_mm:.3f} mm, worst frame RMS "
            f"{np.nanmax(self.lab.frame_rms_mm):.3f} mm, worst {worst:.3f} mm "
            f"({marker}, frame {frame + 1}); hand markers in the hand: RMS "
            f"{self.hand.rms_mm:.3f} mm"
        )


def compare_in_lab(
    model: Mapping[str, np.ndarray], measured: Mapping[str, np.ndarray]
) -> MarkerFit:
    """Model-to-measured distances as they are, in the lab: every marker both hold."""
    chosen = tuple(n for n in model if n in measured)
    diff = np.stack([model[n] - measured[n] for n in chosen], axis=1)
    return MarkerFit(markers=chosen, distance_mm=np.linalg.norm(diff, axis=-1))


def check_task(model: Any, mot: Path, trc: Path) -> TaskCheck:
    """Play one .mot on the model and compare with its .trc (see the module doc)."""
    columns, values, degrees = read_mot(mot)
    measured = read_trc(trc)
    n_trc = len(next(iter(measured.values()))) if measured else 0
    if n_trc != len(values):
        raise KinematicsInputError(
            f"{mot.name} has {len(values)} rows but {trc.name} has {n_trc} frames; expected "
            "one row per frame"
        )
    if not degrees:
        raise KinematicsInputError(f"{mot.name}: inDegrees=no; expected angles in degrees")
    try:
        played = play(model, columns, values, in_degrees=degrees)
    except KinematicsInputError as exc:
        raise KinematicsInputError(f"{mot.name}: {exc}") from exc
    hand = [n for n in played if n not in WRIST_NAMES]
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    return TaskCheck(
        name=mot.stem,
        n_frames=len(values),
        lab=compare_in_lab(played, measured),
        hand=compare_in_hand(played, measured, names=hand),
        unused_coordinates=tuple(n for n in names if n not in columns),
        columns=columns,
        values=values,
    )
