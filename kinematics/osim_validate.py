"""Proof by OpenSim itself that ``model.osim`` plays the ``.mot`` files onto the ``.trc``.

``python -m kinematics validate-opensim DIR`` loads ``DIR/model.osim`` and every ``DIR/*.mot``
with the ``opensim`` package (an optional extra, imported only here), checks that every
column is a coordinate of the model, sets every frame's coordinates, and asks OpenSim for the
model markers in ground. Those are compared with the measured markers of ``DIR/NAME.trc``
(read with OpenSim's own TRC reader, the one the OpenSim application uses).

The comparison is made *in the hand*: for each frame, the model markers are moved by the
rigid best fit (Kabsch) that takes the model's palm markers rigid on metacarpals 2 and 3
(CMC2, MCP2, MCP3, and CMC3 when measured) onto the measured ones. So the arm, whose lengths
are not measured and whose angles come from another model, does not enter; what is left is
how well the hand coordinates reproduce the hand. The figures are the RMS over every hand
marker and frame, the worst frame's RMS, and the worst single distance, in millimetres. The
wrist and forearm markers are reported beside them but not held to the threshold: relative
to the hand they carry the wrist angles, which from a Vicon export are Vicon's own.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, TextIO

import numpy as np

from kinematics.errors import KinematicsInputError
from kinematics.markers import WRIST

PALM_MARKERS: tuple[str, ...] = ("CMC2", "MCP2", "MCP3", "CMC3")
WRIST_NAMES = frozenset(side + m for side in "RL" for m in WRIST)
MISSING_MESSAGE = "the opensim package is not installed; pip install 'ujihand[opensim]'"


def _opensim() -> ModuleType:
    try:
        import opensim
    except ImportError as exc:
        raise KinematicsInputError(MISSING_MESSAGE) from exc
    opensim.Logger.removeFileSink()  # else OpenSim writes opensim.log into the working folder
    return opensim


def load_model(path: str | Path) -> Any:
    """An initialised ``opensim.Model`` (raises KinematicsInputError if OpenSim refuses it)."""
    osim = _opensim()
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
    osim = _opensim()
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
    osim = _opensim()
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
    osim = _opensim()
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
    hand: MarkerFit
    wrist: MarkerFit
    unused_coordinates: tuple[str, ...]

    def line(self) -> str:
        worst, marker, frame = self.hand.worst
        text = (
            f"{self.name}: {self.n_frames} frames, {len(self.hand.markers)} hand markers: "
            f"RMS {self.hand.rms_mm:.3f} mm, worst frame RMS "
            f"{np.nanmax(self.hand.frame_rms_mm):.3f} mm, worst {worst:.3f} mm "
            f"({marker}, frame {frame + 1})"
        )
        if self.wrist.markers:
            text += f"; wrist markers RMS {self.wrist.rms_mm:.3f} mm (not held to the threshold)"
        return text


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
    try:
        played = play(model, columns, values, in_degrees=degrees)
    except KinematicsInputError as exc:
        raise KinematicsInputError(f"{mot.name}: {exc}") from exc
    hand = [n for n in played if n not in WRIST_NAMES]
    wrist = [n for n in played if n in WRIST_NAMES]
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    return TaskCheck(
        name=mot.stem,
        n_frames=len(values),
        hand=compare_in_hand(played, measured, names=hand),
        wrist=compare_in_hand(played, measured, names=wrist),
        unused_coordinates=tuple(n for n in names if n not in columns),
    )


def validate_folder(folder: Path, *, max_rms_mm: float = 2.0, out: TextIO | None = None) -> int:
    """Play every ``folder/*.mot`` on ``folder/model.osim``; print the figures per task.

    Returns
    -------
    int
        0 when every task's hand RMS is at most ``max_rms_mm``, 1 otherwise (a task whose
        columns are not coordinates, or that has no .trc, fails too).

    Raises
    ------
    KinematicsInputError
        OpenSim not installed, no model.osim or no .mot in the folder, or files OpenSim
        cannot read.
    """
    stream = out or sys.stdout
    osim = _opensim()
    folder = Path(folder)
    model_path = folder / "model.osim"
    if not model_path.is_file():
        raise KinematicsInputError(f"{folder}: no model.osim; expected a process output folder")
    mots = sorted(folder.glob("*.mot"))
    if not mots:
        raise KinematicsInputError(f"{folder}: no .mot file; expected a process output folder")
    # OpenSim's info lines would interleave with the figures. Not restored afterwards:
    # restoring the level is itself logged as an info line.
    osim.Logger.setLevelString("Warn")
    model = load_model(model_path)
    print(
        f"{model_path.name}: model {model.getName()}, "
        f"{model.getNumCoordinates()} coordinates, {model.getNumBodies()} bodies, "
        f"{model.getMarkerSet().getSize()} markers",
        file=stream,
    )
    failed = 0
    for mot in mots:
        trc = mot.with_suffix(".trc")
        if not trc.is_file():
            print(f"{mot.stem}: FAIL, no {trc.name} to compare with", file=stream)
            failed += 1
            continue
        try:
            check = check_task(model, mot, trc)
        except KinematicsInputError as exc:
            print(f"{mot.stem}: FAIL, {exc}", file=stream)
            failed += 1
            continue
        ok = check.hand.rms_mm <= max_rms_mm
        failed += not ok
        verdict = "ok" if ok else f"FAIL, above {max_rms_mm:g} mm"
        print(f"{check.line()} -- {verdict}", file=stream)
        if check.unused_coordinates:
            print(
                f"  coordinates not in {mot.name}, held at 0: "
                f"{', '.join(check.unused_coordinates)}",
                file=stream,
            )
    return 1 if failed else 0
