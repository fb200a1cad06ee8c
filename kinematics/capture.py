"""What a reader returns: one capture, its frames, markers and model outputs.

Readers keep what the file holds (labels, subjects, frame numbers, rate, units) and convert
marker positions to millimetres. Mapping labels to the canonical hand marker names is the job
of :mod:`kinematics.markers`, not of the readers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Channel:
    """One labelled time series of a capture.

    Attributes
    ----------
    label : str
        The label exactly as the file has it, e.g. ``"Daphnee:WRIST"``.
    name : str
        The label without its subject prefix, e.g. ``"WRIST"``.
    subject : str
        The subject prefix (text before the first colon), ``""`` when there is none.
    units : str
        Units of the values: ``"mm"`` for markers (converted on reading), as found in the
        file for model outputs (``"deg"``, ``"N/kg"``...), ``""`` when the file gives none.
    values : ndarray, shape (n_frames, n_components)
        float64; NaN where the sample is missing. Markers have 3 components (X, Y, Z).
    """

    label: str
    name: str
    subject: str
    units: str
    values: np.ndarray


@dataclass(frozen=True)
class Capture:
    """One capture (static reference or task) as read from one file.

    Attributes
    ----------
    source : str
        The file name, used in every message about this capture.
    format : str
        ``"vicon-csv"``, ``"vicon-csv-legacy"``, ``"c3d"`` or ``"trc"``.
    rate_hz : float
        Frame rate of the trajectories.
    frames : ndarray of int, shape (n_frames,)
        Frame numbers as the file has them (a cropped trial may start at 695).
    units : str
        Units the file gave for marker positions before conversion (``"mm"`` or ``"m"``).
    markers : tuple of Channel
        Marker trajectories, in millimetres, values of shape (n_frames, 3).
    model_outputs : tuple of Channel
        Model outputs (angles and the like), aligned to ``frames``.
    """

    source: str
    format: str
    rate_hz: float
    frames: np.ndarray
    units: str
    markers: tuple[Channel, ...]
    model_outputs: tuple[Channel, ...] = field(default=())

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def first_frame(self) -> int:
        return int(self.frames[0]) if self.frames.size else 0

    @property
    def subjects(self) -> list[str]:
        """Subject prefixes found, in order of first appearance."""
        seen: dict[str, None] = {}
        for ch in (*self.markers, *self.model_outputs):
            if ch.subject:
                seen.setdefault(ch.subject, None)
        return list(seen)
