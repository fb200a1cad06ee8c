"""A session from files to angles: the library API the command line and the web workers use.

Typical use::

    from kinematics import pipeline
    ref1, ref2 = pipeline.read("ref1.csv"), pipeline.read("ref2.csv")
    tasks = [pipeline.read("grasp.csv")]
    problems = pipeline.check_session(ref1, ref2, tasks, options)   # before queuing
    result = pipeline.process_session(ref1, ref2, tasks, options)
    pipeline.write_outputs(result, "out/")
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kinematics.capture import Capture


@dataclass(frozen=True)
class ProcessOptions:
    """Parameters of one processing run (all recorded in the report)."""

    side: str = "auto"  # "auto" | "right" | "left"
    cmc34: str = "auto"  # "auto" | "measured" | "interpolate"
    max_gap: int = 10  # frames; longer gaps stay missing
    lowpass_hz: float | None = None  # 4th-order zero-lag Butterworth on markers; None = off
    profile: str | None = None  # marker-set profile: a built-in name or a JSON/TOML file path


@dataclass(frozen=True)
class AngleTable:
    """Angles of one task.

    Attributes
    ----------
    frames : ndarray of int, shape (n_frames,)
    time : ndarray, shape (n_frames,)
        Seconds, ``(frame - first_frame) / rate``.
    names : tuple of str
        Column names (see :mod:`kinematics.angles`).
    values : ndarray, shape (n_frames, n_angles)
        Degrees; NaN where an input marker was missing.
    filled : ndarray of bool, shape (n_frames, n_angles)
        True where the angle uses a gap-filled marker sample.
    mot_columns : tuple of str
        The columns written to the ``.mot``, in order (without ``time``).
    """

    frames: np.ndarray
    time: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray
    filled: np.ndarray
    mot_columns: tuple[str, ...] = field(default=())

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]


@dataclass(frozen=True)
class TaskResult:
    """One processed task.

    ``markers`` holds the canonical hand (and wrist/forearm) markers in millimetres in the
    lab frame as measured (original side, after gap filling and filtering), each
    ``(n_frames, 3)``; ``filled`` the matching ``(n_frames,)`` masks.
    """

    name: str
    capture: Capture
    angles: AngleTable
    markers: dict[str, np.ndarray]
    filled: dict[str, np.ndarray]
    qc: dict[str, object]


@dataclass(frozen=True)
class SessionResult:
    side: str  # "right" | "left"
    reference: object  # kinematics.hand.HandReference (reference poses, frames, transforms)
    tasks: tuple[TaskResult, ...]
    report: dict[str, object]  # JSON-ready QC report


@dataclass(frozen=True)
class Problem:
    """One problem found before processing, for a form or an API error."""

    source: str  # file name
    message: str  # one sentence a person can act on


def read(path: str | Path, *, name: str | None = None) -> Capture:
    """Read a Vicon CSV, C3D or TRC file (``name`` overrides the file name in messages)."""
    raise NotImplementedError


def check_session(
    ref1: Capture, ref2: Capture, tasks: Sequence[Capture], options: ProcessOptions
) -> list[Problem]:
    """Everything that would make :func:`process_session` refuse these captures."""
    raise NotImplementedError


def process_session(
    ref1: Capture, ref2: Capture, tasks: Sequence[Capture], options: ProcessOptions
) -> SessionResult:
    """Compute the angles of every task. Raises KinematicsInputError on bad input."""
    raise NotImplementedError


def write_outputs(result: SessionResult, out_dir: str | Path) -> list[Path]:
    """Write NAME.mot, NAME_angles.csv, NAME.trc per task, report.json and model.osim."""
    raise NotImplementedError
