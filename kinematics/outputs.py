"""The files of a processed session: what ``process`` writes into its output folder.

For each task ``NAME``: ``NAME.mot`` (the OpenSim coordinates: the thorax placement in the
lab, then the angles), ``NAME_angles.csv`` (every angle, axial rotations included, with fill
flags), ``NAME.trc`` (the measured markers, interpolated CMC3/CMC4 left out) and
``NAME_ik_setup.xml`` (OpenSim's inverse kinematics on the task, ready to run); for the
session ``model.osim`` and ``report.json``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kinematics import markers
from kinematics.io.angles_csv import write_angles_csv
from kinematics.io.mot import write_mot
from kinematics.io.osim import session_model, write_osim
from kinematics.io.osim_ik import FOLDER, IKSetup, write_ik_setup
from kinematics.io.trc import write_trc
from kinematics.osim_place import PLACEMENT_COORDINATES, placement
from kinematics.precision import ANGLE_DECIMALS, round_values

if TYPE_CHECKING:
    from kinematics.io.osim_parts import OsimModel
    from kinematics.results import AngleTable, SessionResult

__all__ = ["write_outputs"]


def write_outputs(result: SessionResult, out_dir: str | Path) -> list[Path]:
    """Write NAME.mot, NAME_angles.csv, NAME.trc, NAME_ik_setup.xml per task, report.json
    and model.osim.

    The files are written two at a time: their formatting kernels release the GIL, so two
    cores share the work.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs: list[tuple[int, Callable[[], Path]]] = []  # (cells to write, job)
    # The .mot jobs start first: they also place the model in the lab (a kernel that, like
    # the formatters, releases the GIL), the longest step of a task.
    first: list[int] = []
    model = session_model(result)
    setups: list[Path] = []
    for task in result.tasks:
        table = task.angles
        interpolated = {n for n, how in task.qc["cmc34"].items() if how == "interpolated"}  # type: ignore[attr-defined]
        measured = {
            markers.display_name(n, result.side): p
            for n, p in task.markers.items()
            if n not in interpolated
        }
        mot, csv, trc = (out / f"{task.name}{end}" for end in (".mot", "_angles.csv", ".trc"))
        n = len(table.frames)
        columns = PLACEMENT_COORDINATES + table.mot_columns
        setup = IKSetup(
            name=task.name,
            markers=tuple(measured),
            mot_columns=columns,
            time_range=(float(table.time[0]), float(table.time[-1])),
        )
        setups.append(write_ik_setup(out / f"{task.name}_ik_setup.xml", setup, FOLDER))
        first.append(len(jobs))
        jobs += [
            (n * len(columns), partial(_write_mot, mot, model, task.name, table, measured)),
            (2 * table.values.size, partial(write_angles_csv, csv, table)),
            (
                3 * n * len(measured),
                partial(write_trc, trc, table.frames, task.capture.rate_hz, measured),
            ),
        ]
    jobs += [
        (0, partial(write_osim, out / "model.osim", model)),
        (0, partial(_write_report, result, out)),
    ]
    with ThreadPoolExecutor(max_workers=2) as pool:
        # Then the largest files first, so that the two threads finish at about the same time.
        rest = sorted(set(range(len(jobs))) - set(first), key=lambda i: -jobs[i][0])
        order = first + rest
        futures = {i: pool.submit(jobs[i][1]) for i in order}
        return [Path(futures[i].result()) for i in range(len(jobs))] + setups


def _write_mot(
    path: Path, model: OsimModel, name: str, table: AngleTable, measured: dict[str, np.ndarray]
) -> Path:
    columns = PLACEMENT_COORDINATES + table.mot_columns
    # The .mot's table is built once, column by column as the angle table is stored: the
    # angles now, the placement into its first columns once it is computed.
    values = np.empty((len(table.frames), len(columns)), order="F")
    angles = values[:, len(PLACEMENT_COORDINATES) :]
    for j, c in enumerate(table.mot_columns):
        angles[:, j] = table.values[:, table.names.index(c)]
    # The model is placed with the angles as the .mot prints them, so that a run gives the
    # same placement whether its angles were rounded before writing (a stored run) or not.
    printed = round_values(angles).T
    np.radians(printed, out=printed)
    placed = placement(model, dict(zip(table.mot_columns, printed, strict=True)), measured)
    # Angles in degrees (as every .mot coordinate), translations in metres to the micron.
    for j, c in enumerate(PLACEMENT_COORDINATES):
        values[:, j] = np.degrees(placed[c]) if j < 3 else placed[c]
    return write_mot(
        path,
        table.time,
        columns,
        values,
        name=name,
        decimals=[6] * len(PLACEMENT_COORDINATES) + [ANGLE_DECIMALS] * len(table.mot_columns),
    )


def _write_report(result: SessionResult, out: Path) -> Path:
    path = out / "report.json"
    # The report is plain JSON as built (numbers, strings, lists, dicts): no converter.
    path.write_text(json.dumps(result.report, indent=2), encoding="utf-8")
    return path
