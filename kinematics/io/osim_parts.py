"""The OpenSim model's parts as data: frames, solids, bodies, joints, markers, the model.

:mod:`kinematics.io.osim_model` builds them from the subject's references;
:mod:`kinematics.io.osim` writes them as XML and :mod:`kinematics.osim_place` poses them.
Lengths are metres, rotations 3x3 matrices whose columns are the frame's axes.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

__all__ = ["MIRROR", "Axis", "Body", "Frame", "Geometry", "Joint", "Marker", "OsimModel"]

#: The mirror of left-hand models, in every body's coordinates (z -> -z).
MIRROR = np.diag([1.0, 1.0, -1.0])
BONE = (0.89, 0.85, 0.76)


@dataclass(frozen=True)
class Frame:
    """A fixed frame in a body: rotation (3, 3), columns = its axes; translation (3,), m."""

    rotation: np.ndarray
    translation: np.ndarray

    @staticmethod
    def of(transform: np.ndarray) -> Frame:
        """From a 4x4 transform in millimetres."""
        return Frame(np.asarray(transform[:3, :3], float), np.asarray(transform[:3, 3]) / 1000.0)

    @staticmethod
    def at(translation: Iterable[float], rotation: np.ndarray | None = None) -> Frame:
        return Frame(np.eye(3) if rotation is None else rotation, np.asarray(translation, float))

    def mirrored(self) -> Frame:
        return Frame(MIRROR @ self.rotation @ MIRROR, MIRROR @ self.translation)


@dataclass(frozen=True)
class Geometry:
    """An analytic solid: ``kind`` Cylinder (radius, half height along Y), Ellipsoid (radii)
    or Brick (half lengths), centred on ``frame``; sizes in metres."""

    kind: str
    size: tuple[float, ...]
    frame: Frame
    color: tuple[float, float, float] = BONE


@dataclass(frozen=True)
class Body:
    name: str
    geometry: tuple[Geometry, ...] = ()


@dataclass(frozen=True)
class Axis:
    """One rotation of a CustomJoint: a coordinate name ("" for none) and its unit axis."""

    coordinate: str
    axis: np.ndarray


@dataclass(frozen=True)
class Joint:
    """``parent`` ("ground" or a body) to ``child``; a WeldJoint when ``rotations`` is empty.

    ``translations`` (coordinates along the parent offset frame's axes, metres) are applied
    before the rotations: the child sits at ``parent_offset · Tr(t) · R1 · R2 · R3``.
    """

    name: str
    parent: str
    child: str
    parent_offset: Frame
    child_offset: Frame | None = None
    rotations: tuple[Axis, ...] = ()
    translations: tuple[Axis, ...] = ()


@dataclass(frozen=True)
class Marker:
    name: str  # as in the .trc (display name)
    body: str
    location: np.ndarray  # (3,), metres, in the body's frame


@dataclass(frozen=True)
class OsimModel:
    """Everything ``model.osim`` holds, before it is XML."""

    name: str
    side: str
    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...]
    markers: tuple[Marker, ...]
    credits: str
