"""Write a Motion-BIDS tree, one recording at a time (the layout: :mod:`kinematics.bids`).

Only one recording's arrays are held at any time: each is formatted straight from its
arrays into its files in pieces of a few thousand rows (:func:`kinematics.io.fastfmt.iter_table`),
and what is kept until the end (the rows of ``scans.tsv`` and ``sessions.tsv``) is a few
short strings per recording.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from kinematics import angles as angle_dictionary
from kinematics.bids import scans as session_tables
from kinematics.bids import tables
from kinematics.bids.labels import LabelMap
from kinematics.bids.model import DatasetInfo, Participant, Recording
from kinematics.errors import KinematicsInputError
from kinematics.io.fastfmt import iter_table, write_text
from kinematics.precision import ANGLE_DECIMALS

__all__ = ["BIDS_VERSION", "PIPELINE", "POSITION_DECIMALS", "write_bids"]

BIDS_VERSION = "1.9.0"
PIPELINE = "ujihand"  # derivatives/<PIPELINE>/
POSITION_DECIMALS = 4  # decimals of every marker coordinate (0.1 micrometre)


def write_bids(
    root: str | Path,
    info: DatasetInfo,
    participants: Sequence[Participant],
    recordings: Iterable[Recording],
) -> list[Path]:
    """Write ``recordings`` as a Motion-BIDS tree in ``root``, raw data and derived angles.

    Parameters
    ----------
    root : str or path-like
        A folder that does not exist yet or is empty.
    info : DatasetInfo
        The dataset's description.
    participants : sequence of Participant
        Every subject the recordings name (written sorted by BIDS label).
    recordings : iterable of Recording
        Taken one at a time (a generator keeps memory bounded); each is written before the
        next is asked for.

    Returns
    -------
    list of Path
        Every file written, sorted.

    Raises
    ------
    KinematicsInputError
        ``root`` not empty, a recording of an unknown subject, arrays of the wrong shape, two
        codes with the same label or two recordings with the same file name.
    """
    out = Path(root)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise KinematicsInputError(f"{out}: expected an empty folder for the BIDS tree")
    derived = out / "derivatives" / PIPELINE
    subjects = LabelMap("subject")
    by_code: dict[str, tuple[str, Participant]] = {}
    for p in participants:
        if p.code in by_code:
            raise KinematicsInputError(f"participants: subject code {p.code!r} given twice")
        tables.check_participant(p)
        by_code[p.code] = (subjects.label(p.code), p)
    written = [
        *tables.write_description(out, info, BIDS_VERSION, "raw"),
        *tables.write_description(derived, info, BIDS_VERSION, "derivative"),
    ]
    tasks, systems = LabelMap("task"), LabelMap("tracking system")
    sessions: dict[str, LabelMap] = {label: LabelMap("session") for label, _ in by_code.values()}
    facts: dict[str, dict[str, session_tables.SessionFacts]] = defaultdict(dict)
    scans: dict[tuple[str, str], list[tuple[str, ...]]] = {}
    derived_scans: dict[tuple[str, str], list[tuple[str, ...]]] = {}
    stems: set[str] = set()
    events: set[str] = set()
    for rec in recordings:
        if rec.subject not in by_code:
            raise KinematicsInputError(
                f"recording {rec.task!r} of session {rec.session!r}: subject {rec.subject!r} "
                "is not among the participants"
            )
        sub = by_code[rec.subject][0]
        tables.code_cell(rec.session, "session code")
        ses = sessions[sub].label(rec.session)
        given = facts[sub].setdefault(ses, session_tables.SessionFacts.of(rec))
        if given != session_tables.SessionFacts.of(rec):
            raise KinematicsInputError(
                f"recording {rec.task!r} of subject {rec.subject!r}, session {rec.session!r}: "
                f"date {rec.session_date!r} and protocol {rec.protocol!r}, expected those of "
                f"the session's other recordings ({given.date!r}, {given.protocol!r})"
            )
        stem = _stem(sub, ses, tasks.label(rec.task), systems.label(rec.tracking_system), rec.run)
        if stem in stems:
            raise KinematicsInputError(
                f"two recordings of subject {rec.subject!r}, session {rec.session!r}, task "
                f"{rec.task!r}, run {rec.run} with tracking system {rec.tracking_system!r}; "
                "expected different run numbers"
            )
        stems.add(stem)
        _check(rec, stem)
        if rec.events:
            # events are the task's, not the tracking system's: one file per run
            if tables.events_stem(stem) in events:
                raise KinematicsInputError(
                    f"{stem}: a recording of another tracking system of this run has events "
                    "already; expected the events with one of them only"
                )
            events.add(tables.events_stem(stem))
        folder = Path(f"sub-{sub}") / f"ses-{ses}" / "motion"
        written += _write_raw(out / folder, stem, rec)
        filename = f"motion/{stem}_motion.tsv"
        if rec.angle_names:
            written += _write_derived(derived / folder, stem, rec)
            row = session_tables.derived_scan_row(rec, filename)
            derived_scans.setdefault((sub, ses), []).append(row)
        scans.setdefault((sub, ses), []).append(session_tables.scan_row(rec, filename))
    # Only the participants with a recording: BIDS wants a folder for every row.
    present = [(sub, p) for sub, p in by_code.values() if sessions[sub].items()]
    written += tables.write_participants(out, sorted(present, key=lambda row: row[0]))
    for sub, of_subject in facts.items():
        written += session_tables.write_sessions(out / f"sub-{sub}", sub, of_subject)
    for (sub, ses), rows in scans.items():
        folder = out / f"sub-{sub}" / f"ses-{ses}"
        written.append(session_tables.write_scans(folder, sub, ses, rows))
    for (sub, ses), rows in derived_scans.items():
        folder = derived / f"sub-{sub}" / f"ses-{ses}"
        written.append(session_tables.write_scans(folder, sub, ses, rows, derived=True))
    written += tables.write_sidecars(out)
    written.append(session_tables.write_sidecar(out))
    if derived_scans:
        written.append(session_tables.write_sidecar(derived, derived=True))
    return sorted(written)


def _stem(sub: str, ses: str, task: str, system: str, run: int | None) -> str:
    stem = f"sub-{sub}_ses-{ses}_task-{task}_tracksys-{system}"
    return stem if run is None else f"{stem}_run-{run}"


def _check(rec: Recording, stem: str) -> None:
    n = rec.n_frames
    m = len(rec.marker_names)
    k = len(rec.angle_names)
    expected = {
        "positions": (rec.positions, (n, m, 3)),
        "angles": (rec.angles, (n, k)),
        "filled": (rec.filled, (n, k)),
        "quality_flags": (rec.quality_flags, (n,)),
    }
    if not k:
        expected = {"positions": expected["positions"]}
    for name, (array, shape) in expected.items():
        if np.shape(array) != shape:
            raise KinematicsInputError(
                f"{stem}: {name} has shape {np.shape(array)}, expected {shape}"
            )
    if rec.run is not None and not (isinstance(rec.run, int) and rec.run >= 0):
        raise KinematicsInputError(f"{stem}: run {rec.run!r}, expected an integer >= 0 or None")
    if not rec.sampling_hz > 0:
        raise KinematicsInputError(f"{stem}: sampling rate {rec.sampling_hz!r} Hz, expected > 0")
    if rec.role not in ("task", "ref1", "ref2"):
        raise KinematicsInputError(f"{stem}: role {rec.role!r}, expected task, ref1 or ref2")
    session_tables.check(rec, stem)
    if rec.side not in ("right", "left"):
        raise KinematicsInputError(f"{stem}: side {rec.side!r}, expected 'right' or 'left'")
    if rec.angle_descriptions and len(rec.angle_descriptions) != k:
        raise KinematicsInputError(
            f"{stem}: {len(rec.angle_descriptions)} angle descriptions for {k} angles"
        )
    unknown = [a for a in rec.angle_names if a not in angle_dictionary.BY_NAME]
    if unknown and not rec.angle_descriptions:
        raise KinematicsInputError(
            f"{stem}: angles {unknown} are not in the angle dictionary; expected their "
            "descriptions in angle_descriptions"
        )
    for e in rec.events:
        if not 0 <= e.frame < max(n, 1):
            raise KinematicsInputError(
                f"{stem}: event {e.name!r} at frame {e.frame}, expected 0 to {n - 1}"
            )


def _motion_json(rec: Recording, counts: dict[str, int]) -> dict[str, object]:
    content: dict[str, object] = {
        "TaskName": rec.task,
        "SamplingFrequency": rec.sampling_hz,
        "TrackingSystemName": rec.tracking_system,
        "RecordingDuration": round(rec.n_frames / rec.sampling_hz, 6),
        "MotionChannelCount": sum(counts.values()),
        "TrackedPointsCount": len(rec.marker_names),
    }
    content |= {f"{kind}ChannelCount": count for kind, count in counts.items()}
    if rec.manufacturer:
        content["Manufacturer"] = rec.manufacturer
    return content


def _write_raw(folder: Path, stem: str, rec: Recording) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    n, m = rec.n_frames, len(rec.marker_names)
    xyz = np.ascontiguousarray(rec.positions, dtype=np.float64).reshape(n, 3 * m)
    paths = [
        write_text(
            folder / f"{stem}_motion.tsv",
            "",
            iter_table([(xyz, POSITION_DECIMALS)], sep="\t", nan="n/a"),
        ),
        tables.write_channels(folder / f"{stem}_channels.tsv", tables.position_channels(rec)),
        tables.write_json(folder / f"{stem}_motion.json", _motion_json(rec, {"POS": 3 * m})),
    ]
    if rec.events:
        paths += tables.write_events(folder / f"{tables.events_stem(stem)}_events.tsv", rec)
    return paths


def _write_derived(folder: Path, stem: str, rec: Recording) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    k = len(rec.angle_names)
    blocks = [
        (np.asarray(rec.angles, dtype=np.float64), ANGLE_DECIMALS),
        (np.asarray(rec.filled, dtype=bool), 0),
        (np.asarray(rec.quality_flags, dtype=np.float64), 0),
    ]
    content = _motion_json(rec, {"JNTANG": k, "MISC": k + 1})
    return [
        write_text(folder / f"{stem}_motion.tsv", "", iter_table(blocks, sep="\t", nan="n/a")),
        tables.write_channels(folder / f"{stem}_channels.tsv", tables.angle_channels(rec)),
        tables.write_json(folder / f"{stem}_channels.json", tables.angle_channels_sidecar(rec)),
        tables.write_json(folder / f"{stem}_motion.json", content),
    ]
