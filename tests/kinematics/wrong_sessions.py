"""A corpus of wrong sessions, made from simulated good ones the way labs get them wrong.

Each builder takes a :class:`kinematics.simulate.SimulatedSession` and returns new captures
(the simulated ones are never modified). Marker names are the file's labels without the
subject prefix (``PIP3``, ``RWRA``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from kinematics.capture import Capture
from kinematics.simulate import SimulatedSession


def with_markers(capture: Capture, change, *, source: str | None = None) -> Capture:
    """A copy of ``capture`` whose marker values are ``change(name, values)`` (a new array)."""
    channels = tuple(
        dataclasses.replace(ch, values=change(ch.name, ch.values.copy())) for ch in capture.markers
    )
    return dataclasses.replace(capture, markers=channels, source=source or capture.source)


def renamed(capture: Capture, source: str) -> Capture:
    return dataclasses.replace(capture, source=source)


def swapped_references(sim: SimulatedSession) -> tuple[Capture, Capture]:
    """Ref2's file uploaded as Ref1 and Ref1's as Ref2 (names kept as the lab typed them)."""
    return renamed(sim.ref2, "ref1.csv"), renamed(sim.ref1, "ref2.csv")


def moving_ref1(sim: SimulatedSession, marker: str = "FT3", mm: float = 15.0) -> Capture:
    """Ref1 where one fingertip drifts ``mm`` during the second half of the capture."""
    n = sim.ref1.n_frames

    def change(name: str, v: np.ndarray) -> np.ndarray:
        if name == marker:
            ramp = np.clip((np.arange(n) - n / 2) / (n / 4), 0.0, 1.0)
            v[:, 2] += mm * ramp
        return v

    return with_markers(sim.ref1, change)


def task_as_ref1(sim: SimulatedSession) -> Capture:
    """The task file uploaded in the Ref1 field."""
    return renamed(sim.task, "ref1.csv")


def ref1_as_task(sim: SimulatedSession) -> Capture:
    """A copy of Ref1 uploaded as a task."""
    return renamed(sim.ref1, "grasp.csv")


def exchanged(sim: SimulatedSession, a: str, b: str, start: int, stop: int) -> Capture:
    """The task with the labels of markers ``a`` and ``b`` exchanged in frames [start, stop)."""
    src = {ch.name: ch.values for ch in sim.task.markers}

    def change(name: str, v: np.ndarray) -> np.ndarray:
        if name in (a, b):
            other = src[b if name == a else a]
            v[start:stop] = other[start:stop]
        return v

    return with_markers(sim.task, change)


def ghost(sim: SimulatedSession, marker: str, start: int, stop: int, offset_mm=(0, 0, 35)):
    """The task with ``marker`` labelled on a reflection ``offset_mm`` away in [start, stop)."""

    def change(name: str, v: np.ndarray) -> np.ndarray:
        if name == marker:
            v[start:stop] += np.asarray(offset_mm, dtype=float)
        return v

    return with_markers(sim.task, change)


def finger_missing(sim: SimulatedSession, finger: int = 3, fraction: float = 1.0) -> Capture:
    """The task with the PIP, DIP and fingertip markers of ``finger`` missing (empty cells)."""
    gone = {f"PIP{finger}", f"DIP{finger}", f"FT{finger}"}
    n = sim.task.n_frames

    def change(name: str, v: np.ndarray) -> np.ndarray:
        if name in gone:
            v[: int(round(fraction * n))] = np.nan
        return v

    return with_markers(sim.task, change)
