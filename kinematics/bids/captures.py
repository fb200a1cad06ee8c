"""A Motion-BIDS tree written by :func:`kinematics.bids.write_bids` back into capture files,
so that a dataset moves to another installation (``python -m kinematics bids-import``).

For each recording, in ``out/sub-<sub>/ses-<ses>/``: ``<stem>.trc`` (the marker positions
as measured, mm, the original frame numbers) and, when the tree has its angles,
``<stem>_angles.csv`` (the angle table as :mod:`kinematics.io.angles_csv` writes it: every
angle in degrees, its fill flags, the per-frame quality flag). ``out/dataset.json`` holds
the dataset's description, the participants and, per recording, its codes (subject,
session, task, run), the session's date and protocol, role (task, ref1, ref2), hand,
CMC3/CMC4 mode, rate, the trial's label, grasp type, object and repetition, events (name and
frame from the first sample), the processing options of its angles (``options``: the five
of :mod:`kinematics.options`, or null) and the two file names. A session's
``ref1``/``ref2`` recordings and its tasks are what ``python -m kinematics process`` takes.

Recordings are read and written one at a time.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from kinematics.bids.model import Recording
from kinematics.bids.reader import iter_recording_files, read_description, read_participants
from kinematics.bids.writer import POSITION_DECIMALS
from kinematics.errors import KinematicsInputError
from kinematics.io.angles_csv import write_angles_csv
from kinematics.io.trc import write_trc
from kinematics.precision import ANGLE_DECIMALS
from kinematics.results import AngleTable

__all__ = ["import_tree", "write_markers"]


def write_markers(rec: Recording, path: Path) -> Path:
    """The recording's markers as a TRC file: mm, the original frame numbers, the decimals
    of the tree (what :func:`kinematics.io.read_capture` reads back to the same numbers)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = rec.first_frame + np.arange(rec.n_frames)
    markers = {name: rec.positions[:, j] for j, name in enumerate(rec.marker_names)}
    return write_trc(path, frames, rec.sampling_hz, markers, decimals=POSITION_DECIMALS)


def import_tree(root: str | Path, out: str | Path) -> list[Path]:
    """Write the captures of the BIDS tree at ``root`` into the empty folder ``out``.

    Returns every file written, sorted. Raises :class:`KinematicsInputError` naming the
    file when the tree is not one this library wrote, or ``out`` is not empty.
    """
    source, target = Path(root), Path(out)
    info = read_description(source)  # refuses a tree this library did not write
    if target.exists() and (not target.is_dir() or any(target.iterdir())):
        raise KinematicsInputError(f"{target}: expected an empty folder for the captures")
    participants = read_participants(source)
    written: list[Path] = []
    entries = []
    for motion, rec in iter_recording_files(source):
        folder = target / motion.parent.parent  # sub-<sub>/ses-<ses>
        stem = motion.name.removesuffix("_motion.tsv")
        trc = write_markers(rec, folder / f"{stem}.trc")
        written.append(trc)
        frames = rec.first_frame + np.arange(rec.n_frames)
        angles = None
        if rec.angle_names:
            table = AngleTable(
                frames=frames,
                time=np.arange(rec.n_frames) / rec.sampling_hz,
                names=rec.angle_names,
                values=rec.angles,
                filled=rec.filled,
                flags=rec.quality_flags,
            )
            angles = write_angles_csv(folder / f"{stem}_angles.csv", table, decimals=ANGLE_DECIMALS)
            written.append(angles)
        entries.append(
            {
                "subject": rec.subject,
                "session": rec.session,
                "task": rec.task,
                "run": rec.run,
                "role": rec.role,
                "side": rec.side,
                "cmc34": rec.cmc34,
                "tracking_system": rec.tracking_system,
                "manufacturer": rec.manufacturer,
                "sampling_hz": rec.sampling_hz,
                "first_frame": rec.first_frame,
                "n_frames": rec.n_frames,
                "session_date": rec.session_date,
                "protocol": rec.protocol,
                "label": rec.label,
                "grasp_type": rec.grasp_type,
                "object_name": rec.object_name,
                "repetition": rec.repetition,
                "options": None if rec.options is None else rec.options.values(),
                "events": [{"name": e.name, "frame": e.frame} for e in rec.events],
                "markers_file": trc.relative_to(target).as_posix(),
                "angles_file": angles.relative_to(target).as_posix() if angles else None,
            }
        )
    content = {
        "dataset": dataclasses.asdict(info),
        "participants": [dataclasses.asdict(p) for p in participants],
        "recordings": entries,
    }
    index = target / "dataset.json"
    text = json.dumps(content, indent=2, sort_keys=True, ensure_ascii=False) + "\n"
    index.write_bytes(text.encode("utf-8"))
    written.append(index)
    return sorted(written)
