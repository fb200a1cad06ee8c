"""What processing returns: the angle table of a task, a processed task, a session.

:func:`kinematics.pipeline.process_session` builds them; :mod:`kinematics.outputs` writes
them to files; the web workers store them per trial. Every array is time-first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kinematics.capture import Capture
from kinematics.hand import HandReference

__all__ = ["AngleTable", "Problem", "SessionResult", "TaskResult"]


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
    flags : ndarray of uint8, shape (n_frames,), optional
        Per frame, the quality flag bits of :mod:`kinematics.quality.taskcheck` (0: nothing
        found); None when the task was not checked.
    """

    frames: np.ndarray
    time: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray
    filled: np.ndarray
    mot_columns: tuple[str, ...] = field(default=())
    flags: np.ndarray | None = None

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
    reference: HandReference
    tasks: tuple[TaskResult, ...]
    report: dict[str, object]  # JSON-ready QC report


@dataclass(frozen=True)
class Problem:
    """One problem found before processing, for a form or an API error."""

    source: str  # file name
    message: str  # one sentence a person can act on
    code: str = ""  # a quality check's code (kinematics.quality): a refusal one may override
