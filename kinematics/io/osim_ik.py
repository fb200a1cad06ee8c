"""OpenSim inverse kinematics setup files (``NAME_ik_setup.xml``), one per task.

Each file is an ``InverseKinematicsTool`` document that runs as it is, with
``opensim-cmd run-tool NAME_ik_setup.xml`` or the GUI's Tools > Inverse Kinematics > Load.
Its paths are relative to the setup file's folder, so the files are written with the paths
of the folder they go into: the ``process`` output folder (everything side by side) or a
bundle (``model.osim``, ``markers/``, ``motions/``, ``ik/``).

What the tool is asked
----------------------
- Marker tasks: every marker of the task's ``.trc``, weight 1 (the model holds the same
  markers: interpolated CMC3/CMC4 are in neither).
- Coordinates kept: the shoulder and elbow coordinates, which no marker sees (the hand
  marker set has none on the arm). They are held at the ``.mot`` values by coordinate tasks
  (at 0 when the ``.mot`` has no arm columns). The thorax placement moves freely, so the
  arm's values do not constrain where the forearm goes: the kept coordinates only remove
  the redundancy between the arm and the placement.
- Coordinates fitted: every other one (the thorax placement, the wrist and every hand
  coordinate), by the least-squares fit of the model markers to the measured ones.
- The result goes to ``NAME_ik.mot`` and OpenSim's marker errors to
  ``NAME_ik_marker_errors.sto``, beside the setup file.

OpenSim's Python and command-line tools resolve the paths from the working folder, the GUI
from the setup file's folder: run the tool from the folder that holds the setup file and
both agree.
"""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinematics.angles import MOT_ARM_COLUMNS
from kinematics.errors import KinematicsInputError
from kinematics.io.mot import parse_mot

__all__ = [
    "KEPT_COORDINATES",
    "KEPT_WEIGHT",
    "IKSetup",
    "BUNDLE",
    "FOLDER",
    "Layout",
    "setup_bytes",
    "setup_from_files",
    "setup_xml",
    "trc_marker_names",
    "write_ik_setup",
]

#: Coordinates no marker sees, held at the .mot values.
KEPT_COORDINATES: tuple[str, ...] = tuple(c for c in MOT_ARM_COLUMNS if not c.startswith("wrist_"))
#: Weight of the coordinate tasks that hold them. Any positive weight keeps them exactly,
#: since the free placement absorbs the arm; a weight far from the markers' (1, in m²)
#: makes the problem badly scaled and OpenSim's solver several times slower.
KEPT_WEIGHT = 1.0
#: The solver's accuracy. OpenSim's default, 1e-5, stops with up to 1° left on the distal
#: joints (a 0.1 mm marker error on a 20 mm segment); 1e-7 leaves under 0.1°.
ACCURACY = 1e-7


@dataclass(frozen=True)
class Layout:
    """Paths written into a setup file, relative to the folder the setup file is in."""

    model: str
    markers: str  # with {name} for the task name
    motion: str
    output: str

    def paths(self, name: str) -> dict[str, str]:
        return {
            k: v.format(name=name)
            for k, v in (
                ("model", self.model),
                ("markers", self.markers),
                ("motion", self.motion),
                ("output", self.output),
            )
        }


#: The ``process`` output folder: setup files and results beside the .mot and .trc.
FOLDER = Layout("model.osim", "{name}.trc", "{name}.mot", "{name}_ik.mot")
#: A bundle: setup files in ``ik/``, results beside them.
BUNDLE = Layout("../model.osim", "../markers/{name}.trc", "../motions/{name}.mot", "{name}_ik.mot")


@dataclass(frozen=True)
class IKSetup:
    """What one task's setup file asks: its markers, kept coordinates and time range (s)."""

    name: str
    markers: tuple[str, ...]
    mot_columns: tuple[str, ...]
    time_range: tuple[float, float]

    @property
    def kept(self) -> tuple[tuple[str, bool], ...]:
        """``(coordinate, from the .mot)`` for every kept coordinate."""
        return tuple((c, c in self.mot_columns) for c in KEPT_COORDINATES)


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib: str) -> ET.Element:
    el = ET.SubElement(parent, tag, attrib)
    if text is not None:
        el.text = text
    return el


def setup_xml(setup: IKSetup, layout: Layout) -> ET.ElementTree:
    """The setup document of one task for ``layout``."""
    paths = layout.paths(setup.name)
    doc = ET.Element("OpenSimDocument", Version="40000")
    tool = _sub(doc, "InverseKinematicsTool", name=setup.name)
    results = str(Path(paths["output"]).parent)
    _sub(tool, "results_directory", results)
    _sub(tool, "model_file", paths["model"])
    _sub(tool, "constraint_weight", "Inf")
    _sub(tool, "accuracy", f"{ACCURACY:g}")
    tasks = _sub(_sub(tool, "IKTaskSet", name=f"{setup.name}_tasks"), "objects")
    tasks.append(ET.Comment(" every marker of the .trc, weight 1 "))
    for marker in setup.markers:
        task = _sub(tasks, "IKMarkerTask", name=marker)
        _sub(task, "apply", "true")
        _sub(task, "weight", "1")
    tasks.append(
        ET.Comment(
            " kept at the .mot values (no marker on the arm); every other coordinate, the "
            "thorax placement, the wrist and the hand, is fitted to the markers "
        )
    )
    for coordinate, from_file in setup.kept:
        task = _sub(tasks, "IKCoordinateTask", name=coordinate)
        _sub(task, "apply", "true")
        _sub(task, "weight", f"{KEPT_WEIGHT:g}")
        _sub(task, "value_type", "from_file" if from_file else "default_value")
        _sub(task, "value", "0")
    _sub(tool, "marker_file", paths["markers"])
    _sub(tool, "coordinate_file", paths["motion"])
    start, end = setup.time_range
    _sub(tool, "time_range", f"{start:.6f} {end:.6f}")
    _sub(tool, "report_errors", "true")
    _sub(tool, "output_motion_file", paths["output"])
    _sub(tool, "report_marker_locations", "false")
    tree = ET.ElementTree(doc)
    ET.indent(tree, space="\t")
    return tree


def setup_bytes(setup: IKSetup, layout: Layout) -> bytes:
    """:func:`setup_xml` as the bytes of a file."""
    buffer = io.BytesIO()
    setup_xml(setup, layout).write(buffer, encoding="UTF-8", xml_declaration=True)
    return buffer.getvalue()


def write_ik_setup(path: str | Path, setup: IKSetup, layout: Layout = FOLDER) -> Path:
    """Write one task's setup file; ``layout`` gives the paths it names."""
    out = Path(path)
    setup_xml(setup, layout).write(out, encoding="UTF-8", xml_declaration=True)
    return out


def trc_marker_names(head: bytes, source: str) -> tuple[str, ...]:
    """Marker names of a ``.trc`` from its first lines (the 4th line names the markers)."""
    lines = head.split(b"\n", 4)
    if len(lines) < 4 or not lines[3].startswith(b"Frame#"):
        raise KinematicsInputError(f"{source}, line 4: expected 'Frame#' and the marker names")
    cells = lines[3].decode("utf-8", "replace").rstrip("\r").split("\t")
    return tuple(c.strip() for c in cells[2::3] if c.strip())


def setup_from_files(name: str, mot: bytes, trc_head: bytes) -> IKSetup:
    """The setup of a task from its ``.mot`` file's bytes and the first lines of its ``.trc``.

    The time range is the ``.mot``'s first and last time; the markers are the ``.trc``'s.
    """
    columns, values = parse_mot(mot, f"{name}.mot")
    if not len(values) or columns[:1] != ["time"]:
        raise KinematicsInputError(f"{name}.mot: expected a time column and rows")
    time = values[:, 0]
    return IKSetup(
        name=name,
        markers=trc_marker_names(trc_head, f"{name}.trc"),
        mot_columns=tuple(columns[1:]),
        time_range=(float(np.nanmin(time)), float(np.nanmax(time))),
    )
