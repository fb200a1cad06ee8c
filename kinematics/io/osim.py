"""The subject's OpenSim model (``model.osim``): 30 coordinates that play the ``.mot``.

The model of :mod:`kinematics.io.osim_model` is written here as OpenSim 4.x XML, with
:mod:`xml.etree.ElementTree` so that writing it needs no OpenSim. Every coordinate's range is
±180° and unclamped, so that outliers show instead of being clipped. Masses are those of the
visible solids at a uniform density; the model is meant for kinematics.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Collection, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kinematics.hand import HandReference
from kinematics.io.osim_model import (
    MARKER_BODIES,
    Axis,
    Body,
    Frame,
    Geometry,
    Joint,
    Marker,
    OsimModel,
    build_model,
)

if TYPE_CHECKING:
    from kinematics.results import SessionResult

__all__ = [
    "COORDINATE_RANGE",
    "TRANSLATION_RANGE",
    "DENSITY_KG_M3",
    "DOCUMENT_VERSION",
    "MARKER_BODIES",
    "Axis",
    "Body",
    "Frame",
    "Geometry",
    "Joint",
    "Marker",
    "OsimModel",
    "build_model",
    "model_xml",
    "session_model",
    "write_osim",
]

#: OpenSim document version written (4.0 format; later 4.x releases read and update it).
DOCUMENT_VERSION = "40000"
#: Every coordinate's range, radians (wide on purpose: outliers must stay visible).
COORDINATE_RANGE = (-np.pi, np.pi)
#: Range of the placement translations, metres (the extent of any capture volume).
TRANSLATION_RANGE = (-10.0, 10.0)
DENSITY_KG_M3 = 1100.0


def _num(x: float) -> str:
    return f"{float(x) + 0.0:.17g}"


def _vec(values: Iterable[float]) -> str:
    return " ".join(_num(v) for v in values)


def _xyz_body_fixed(r: np.ndarray) -> tuple[float, float, float]:
    """Angles (a, b, c) with ``r = Rx(a) · Ry(b) · Rz(c)``, OpenSim's frame orientation."""
    cos_b = float(np.hypot(r[0, 0], r[0, 1]))
    b = float(np.arctan2(r[0, 2], cos_b))  # well conditioned near ±90°, unlike arcsin
    if cos_b > 1e-12:
        return float(np.arctan2(-r[1, 2], r[2, 2])), b, float(np.arctan2(-r[0, 1], r[0, 0]))
    return float(np.arctan2(r[2, 1], r[1, 1])), b, 0.0


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib: str) -> ET.Element:
    el = ET.SubElement(parent, tag, attrib)
    if text is not None:
        el.text = text
    return el


def _offset_frame(parent: ET.Element, name: str, socket_parent: str, frame: Frame) -> None:
    el = _sub(parent, "PhysicalOffsetFrame", name=name)
    _sub(el, "socket_parent", socket_parent)
    _sub(el, "translation", _vec(frame.translation))
    _sub(el, "orientation", _vec(_xyz_body_fixed(frame.rotation)))


def _mass_properties(geometry: tuple[Geometry, ...]) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass (kg), mass centre (3,) and principal inertia (3,) of the first solid."""
    if not geometry:
        return 0.0, np.zeros(3), np.zeros(3)
    g = geometry[0]
    if g.kind == "Cylinder":
        r, h = g.size[0], 2.0 * g.size[1]
        m = DENSITY_KG_M3 * np.pi * r * r * h
        side = m * (3 * r * r + h * h) / 12.0
        inertia = np.array([side, m * r * r / 2.0, side])
    elif g.kind == "Ellipsoid":
        a, b, c = g.size
        m = DENSITY_KG_M3 * 4.0 / 3.0 * np.pi * a * b * c
        inertia = m / 5.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    else:
        a, b, c = (2.0 * s for s in g.size)
        m = DENSITY_KG_M3 * a * b * c
        inertia = m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    return float(m), g.frame.translation, inertia


def _body_xml(parent: ET.Element, body: Body) -> None:
    el = _sub(parent, "Body", name=body.name)
    if body.geometry:
        components = _sub(el, "components")
        for i, g in enumerate(body.geometry):
            frame_name = f"{body.name}_geometry_{i + 1}"
            frame = _sub(components, "PhysicalOffsetFrame", name=frame_name)
            attached = _sub(frame, "attached_geometry")
            solid = _sub(attached, g.kind, name=f"{frame_name}_{g.kind.lower()}")
            _sub(solid, "socket_frame", "..")
            appearance = _sub(solid, "Appearance")
            _sub(appearance, "color", _vec(g.color))
            if g.kind == "Cylinder":
                _sub(solid, "radius", _num(g.size[0]))
                _sub(solid, "half_height", _num(g.size[1]))
            else:
                _sub(solid, "radii" if g.kind == "Ellipsoid" else "half_lengths", _vec(g.size))
            _sub(frame, "socket_parent", "..")
            _sub(frame, "translation", _vec(g.frame.translation))
            _sub(frame, "orientation", _vec(_xyz_body_fixed(g.frame.rotation)))
    mass, centre, inertia = _mass_properties(body.geometry)
    _sub(el, "mass", _num(mass))
    _sub(el, "mass_center", _vec(centre))
    _sub(el, "inertia", _vec([*inertia, 0.0, 0.0, 0.0]))


def _path(body: str) -> str:
    return "/ground" if body == "ground" else f"/bodyset/{body}"


def _joint_xml(parent: ET.Element, joint: Joint) -> None:
    kind = "CustomJoint" if joint.rotations else "WeldJoint"
    el = _sub(parent, kind, name=joint.name)
    parent_frame, child_frame = f"{joint.parent}_offset", f"{joint.child}_offset"
    _sub(el, "socket_parent_frame", parent_frame)
    _sub(el, "socket_child_frame", child_frame if joint.child_offset else _path(joint.child))
    if joint.rotations:
        coordinates = _sub(el, "coordinates")
        for a, span in [(a, COORDINATE_RANGE) for a in joint.rotations] + [
            (a, TRANSLATION_RANGE) for a in joint.translations
        ]:
            if a.coordinate:
                c = _sub(coordinates, "Coordinate", name=a.coordinate)
                _sub(c, "default_value", "0")
                _sub(c, "default_speed_value", "0")
                _sub(c, "range", _vec(span))
                _sub(c, "clamped", "false")
                _sub(c, "locked", "false")
    frames = _sub(el, "frames")
    _offset_frame(frames, parent_frame, _path(joint.parent), joint.parent_offset)
    if joint.child_offset is not None:
        _offset_frame(frames, child_frame, _path(joint.child), joint.child_offset)
    if not joint.rotations:
        return
    transform = _sub(el, "SpatialTransform")
    for i, a in enumerate(joint.rotations, start=1):
        axis = _sub(transform, "TransformAxis", name=f"rotation{i}")
        _sub(axis, "coordinates", a.coordinate)
        _sub(axis, "axis", _vec(a.axis))
        if a.coordinate:
            f = _sub(axis, "LinearFunction", name="function")
            _sub(f, "coefficients", "1 0")
        else:
            f = _sub(axis, "Constant", name="function")
            _sub(f, "value", "0")
    moves = joint.translations or tuple(Axis("", d) for d in np.eye(3))
    for i, a in enumerate(moves, start=1):
        axis = _sub(transform, "TransformAxis", name=f"translation{i}")
        _sub(axis, "coordinates", a.coordinate)
        _sub(axis, "axis", _vec(a.axis))
        if a.coordinate:
            f = _sub(axis, "LinearFunction", name="function")
            _sub(f, "coefficients", "1 0")
        else:
            f = _sub(axis, "Constant", name="function")
            _sub(f, "value", "0")


def model_xml(model: OsimModel) -> ET.ElementTree:
    """The model as an OpenSim 4.x document."""
    doc = ET.Element("OpenSimDocument", Version=DOCUMENT_VERSION)
    if model.side == "left":
        doc.append(ET.Comment(" LEFT HAND, MIRRORED: see the credits of the model. "))
    root = _sub(doc, "Model", name=model.name)
    _sub(root, "credits", model.credits)
    _sub(root, "publications", "UJI-Hand model: Sancho-Bru et al. 2014")
    _sub(root, "length_units", "meters")
    _sub(root, "force_units", "N")
    _sub(root, "gravity", "0 -9.8066499999999994 0")
    objects = _sub(_sub(root, "BodySet", name="bodyset"), "objects")
    for b in model.bodies:
        _body_xml(objects, b)
    objects = _sub(_sub(root, "JointSet", name="jointset"), "objects")
    for j in model.joints:
        _joint_xml(objects, j)
    objects = _sub(_sub(root, "MarkerSet", name="markerset"), "objects")
    for m in model.markers:
        el = _sub(objects, "Marker", name=m.name)
        _sub(el, "socket_parent_frame", _path(m.body))
        _sub(el, "location", _vec(m.location))
    tree = ET.ElementTree(doc)
    ET.indent(tree, space="\t")
    return tree


def session_model(
    source: SessionResult | HandReference,
    *,
    subject: str | None = None,
    interpolated: Collection[str] | None = None,
) -> OsimModel:
    """The subject's model of a processed session or of a reference.

    Parameters
    ----------
    source : SessionResult or HandReference
        A processed session (its side, subject and CMC3/CMC4 mode are used) or a reference.
    subject : str, optional
        Overrides the subject name (default: the first task's subject, else "subject").
    interpolated : collection of str, optional
        Markers not measured; default for a session: CMC3 and CMC4 when interpolated.
    """
    if isinstance(source, HandReference):
        reference, default_subject, default_interp = source, "subject", frozenset[str]()
    else:
        reference = source.reference
        tasks_subject = [str(t.qc.get("subject") or "") for t in source.tasks]
        default_subject = next((s for s in tasks_subject if s), "subject")
        default_interp = (
            frozenset({"CMC3", "CMC4"})
            if source.report.get("cmc34") == "interpolate"
            else frozenset()
        )
    return build_model(
        reference,
        subject=subject or default_subject,
        interpolated=default_interp if interpolated is None else interpolated,
    )


def write_osim(
    path: str | Path,
    source: SessionResult | HandReference | OsimModel,
    *,
    subject: str | None = None,
    interpolated: Collection[str] | None = None,
) -> Path:
    """Write the subject's ``.osim`` model.

    Parameters
    ----------
    path : str or Path
    source : SessionResult, HandReference or OsimModel
        A model, or what :func:`session_model` builds one from (with ``subject`` and
        ``interpolated``).

    Returns
    -------
    Path
    """
    model = (
        source
        if isinstance(source, OsimModel)
        else session_model(source, subject=subject, interpolated=interpolated)
    )
    out = Path(path)
    model_xml(model).write(out, encoding="UTF-8", xml_declaration=True)
    return out
