"""OpenSim's inverse kinematics as an independent check of the ``.mot`` angles.

``python -m kinematics validate-opensim --ik`` runs OpenSim's ``InverseKinematicsTool`` with
each task's shipped setup file (``NAME_ik_setup.xml``, see :mod:`kinematics.io.osim_ik`)
and compares its result with our ``.mot``. The two are different methods on the same model
and markers: ours computes every joint angle directly from the segment frames the markers
define; OpenSim's fits all the model's coordinates at once, least squares over every marker.
On exact markers both reproduce the same angles; on noisy ones they part, and by how much is
the figure reported: per coordinate, the RMS and the largest difference over the frames, in
degrees (wrapped to ±180°), and for the thorax placement the angle between the two
orientations (degrees) and the distance between the two positions (millimetres). OpenSim's
own marker errors (the RMS over markers of each frame, and the largest single error) are
reported beside them.

The tool's results are written to a temporary folder, never beside the user's files.
"""

from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from kinematics.angles import MOT_HAND_COLUMNS
from kinematics.errors import KinematicsInputError
from kinematics.io.osim_model import PLACEMENT_COORDINATES

__all__ = ["IKComparison", "compare_ik", "run_ik"]


@dataclass(frozen=True)
class IKComparison:
    """OpenSim's IK against our ``.mot`` for one task.

    Attributes
    ----------
    n_frames : int
    coordinates : tuple of str
        Angle coordinates compared (the placement excluded).
    rms_deg, max_deg : ndarray, shape (n_coordinates,)
    placement_rms_deg, placement_rms_mm : float
        Orientation and position of the thorax placement.
    marker_rms_mm, marker_max_mm : float
        OpenSim's marker errors: mean over frames of the per-frame RMS, and the largest one.
    """

    n_frames: int
    coordinates: tuple[str, ...]
    rms_deg: np.ndarray
    max_deg: np.ndarray
    placement_rms_deg: float
    placement_rms_mm: float
    marker_rms_mm: float
    marker_max_mm: float

    @property
    def worst_hand(self) -> tuple[str, float]:
        """(coordinate, RMS deg) of the hand coordinate with the largest RMS difference."""
        hand = [k for k, c in enumerate(self.coordinates) if c in MOT_HAND_COLUMNS]
        if not hand:
            return "", float("nan")
        k = max(hand, key=lambda i: self.rms_deg[i])
        return self.coordinates[k], float(self.rms_deg[k])

    def lines(self) -> list[str]:
        out = [
            f"  OpenSim IK, {self.n_frames} frames: marker errors RMS {self.marker_rms_mm:.3f} mm, "
            f"largest {self.marker_max_mm:.3f} mm; thorax placement differs by "
            f"{self.placement_rms_deg:.3f} deg and {self.placement_rms_mm:.3f} mm RMS",
            f"  {'coordinate':<22} {'RMS deg':>8} {'max deg':>8}   (OpenSim IK minus our .mot)",
        ]
        out += [
            f"  {c:<22} {r:8.3f} {m:8.3f}"
            for c, r, m in zip(self.coordinates, self.rms_deg, self.max_deg, strict=True)
        ]
        return out


def run_ik(osim: object, setup: Path, out_dir: Path) -> tuple[Path, Path]:
    """Run the setup file's InverseKinematicsTool; results go to ``out_dir``.

    The tool resolves the setup's relative paths from the working folder, so it is run from
    the setup file's folder. Returns the paths of the motion and of the marker errors.
    """
    name = setup.name.removesuffix("_ik_setup.xml")
    motion, errors = out_dir / f"{name}_ik.mot", out_dir / f"{name}_ik_marker_errors.sto"
    here = Path.cwd()
    log = out_dir / "opensim_output.txt"
    saved = os.dup(1)
    try:
        # The tool prints a model summary on the process's standard output, past OpenSim's
        # log level; it is kept in a file, and quoted when the tool fails.
        sys.stdout.flush()
        with log.open("wb") as sink:
            os.dup2(sink.fileno(), 1)
        os.chdir(setup.parent)
        tool = osim.InverseKinematicsTool(setup.name)  # type: ignore[attr-defined]
        tool.setOutputMotionFileName(str(motion))
        tool.setResultsDir(str(out_dir))
        ok = tool.run()
    except RuntimeError as exc:
        ok, failure = False, str(exc).splitlines()[0]
    else:
        failure = ""
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.chdir(here)
    if not ok or not motion.is_file():
        said = [ln for ln in log.read_text(errors="replace").splitlines() if "[error]" in ln]
        raise KinematicsInputError(
            f"{setup.name}: OpenSim's IK wrote no result ({'; '.join(said[:2]) or failure})"
        )
    return motion, errors


def _table(osim: object, path: Path) -> tuple[list[str], np.ndarray]:
    table = osim.TimeSeriesTable(str(path))  # type: ignore[attr-defined]
    labels = list(table.getColumnLabels())
    return labels, table.getMatrix().to_numpy().reshape(table.getNumRows(), len(labels))


def _poses(columns: list[str], values: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    if not all(c in columns for c in PLACEMENT_COORDINATES):
        return None
    v = np.stack([values[:, columns.index(c)] for c in PLACEMENT_COORDINATES], axis=1)
    return v[:, :3], v[:, 3:] * 1000.0


def compare_ik(
    osim: object, setup: Path, columns: tuple[str, ...], values: np.ndarray
) -> IKComparison:
    """Run OpenSim's IK with ``setup`` and compare it with our ``.mot`` (columns, values).

    ``values``: (n_frames, n_columns), degrees for angles and metres for translations.
    """
    with tempfile.TemporaryDirectory(prefix="ujihand-ik-") as tmp:
        motion, errors = run_ik(osim, setup, Path(tmp))
        ik_columns, ik = _table(osim, motion)
        error_columns, error = _table(osim, errors) if errors.is_file() else ([], np.zeros((0, 0)))
    if len(ik) != len(values):
        raise KinematicsInputError(
            f"{setup.name}: OpenSim's IK gave {len(ik)} frames for {len(values)} in the .mot; "
            "expected the setup's time range to cover the motion"
        )
    ours = list(columns)
    names = tuple(c for c in ours if c in ik_columns and c not in PLACEMENT_COORDINATES)
    diff = (
        np.stack([ik[:, ik_columns.index(c)] - values[:, ours.index(c)] for c in names], axis=1)
        if names
        else np.zeros((len(values), 0))
    )
    diff = (diff + 180.0) % 360.0 - 180.0
    rms = np.sqrt(np.nanmean(diff * diff, axis=0))
    largest = np.nanmax(np.abs(diff), axis=0)
    a, b = _poses(ours, values), _poses(ik_columns, ik)
    if a is None or b is None:
        turn = shift = np.full(len(values), np.nan)
    else:
        ra = Rotation.from_euler("XZY", np.nan_to_num(a[0]), degrees=True)
        rb = Rotation.from_euler("XZY", np.nan_to_num(b[0]), degrees=True)
        turn = np.degrees((ra.inv() * rb).magnitude())
        shift = np.linalg.norm(a[1] - b[1], axis=1)
    frame_rms = (
        error[:, error_columns.index("marker_error_RMS")] * 1000.0
        if "marker_error_RMS" in error_columns
        else np.full(1, np.nan)
    )
    frame_max = (
        error[:, error_columns.index("marker_error_max")] * 1000.0
        if "marker_error_max" in error_columns
        else np.full(1, np.nan)
    )
    return IKComparison(
        n_frames=len(ik),
        coordinates=names,
        rms_deg=rms,
        max_deg=largest,
        placement_rms_deg=float(np.sqrt(np.nanmean(turn * turn))),
        placement_rms_mm=float(np.sqrt(np.nanmean(shift * shift))),
        marker_rms_mm=float(np.nanmean(frame_rms)),
        marker_max_mm=float(np.nanmax(frame_max)),
    )
