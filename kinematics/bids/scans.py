"""The session tables of a Motion-BIDS tree, written and read back.

- ``sub-<sub>/sub-<sub>_sessions.tsv`` (+ ``.json``): per session its ``session_code`` (the
  lab's label), ``date`` (``YYYY-MM-DD``) and ``protocol``.
- ``sub-<sub>/ses-<ses>/sub-<sub>_ses-<ses>_scans.tsv``, raw data: per recording its
  ``role``, ``hand``, ``cmc34``, ``first_frame`` and the trial's ``trial_label``,
  ``grasp_type`` (Feix number), ``object`` and ``repetition``.
- the same ``scans.tsv`` in ``derivatives/ujihand/``: per derived recording the processing
  options its angles were computed with, one column per option of
  :mod:`kinematics.options` (``side``, ``cmc34``, ``max_gap`` in frames, ``lowpass_hz`` in
  Hz, ``profile``).

BIDS allows extra columns in these files when a JSON sidecar describes them: ``scans.json``
at the root of each dataset (raw and derivative) covers every ``scans.tsv`` below it, and
each subject's ``sessions.json`` its ``sessions.tsv``. ``n/a`` stands for a value not recorded
(for ``lowpass_hz``: no filter).

Trees written before a column existed read back with the value not recorded.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

from kinematics.bids import tables
from kinematics.bids.model import Recording
from kinematics.errors import KinematicsInputError
from kinematics.options import OPTIONS, ProcessOptions, problems

__all__ = ["FEIX_GRASPS", "SessionFacts"]

#: Grasp types of the Feix taxonomy: numbers 1 to 33.
FEIX_GRASPS = 33
# scans.tsv's cmc34 column; "interpolate" is the processing option's word (report["cmc34"])
CMC34 = {"": "n/a", "measured": "measured", "interpolated": "interpolated",
         "interpolate": "interpolated"}  # fmt: skip

SESSION_COLUMNS = ("session_id", "session_code", "date", "protocol")
SCAN_COLUMNS = (
    "filename", "role", "hand", "cmc34", "first_frame", "trial_label", "grasp_type", "object",
    "repetition",
)  # fmt: skip
DERIVED_SCAN_COLUMNS = ("filename", *(o.name for o in OPTIONS))

_SESSION_SIDECAR = {
    "session_code": {"Description": "the session's label in the lab"},
    "date": {"Description": "the date of the session, YYYY-MM-DD"},
    "protocol": {"Description": "the protocol the session followed, as named in the lab"},
}
SCANS_SIDECAR = {
    "role": {
        "Description": "what the recording is in its session",
        "Levels": {
            "task": "a task",
            "ref1": "static reference of the fingers (flat hand)",
            "ref2": "static reference of the thumb",
        },
    },
    "hand": {
        "Description": "the hand recorded",
        "Levels": {"right": "right hand", "left": "left hand"},
    },
    "cmc34": {
        "Description": "how the CMC3 and CMC4 markers were obtained",
        "Levels": {
            "measured": "markers on the 3rd and 4th metacarpal bases were recorded",
            "interpolated": "positions interpolated from the other hand markers",
        },
    },
    "first_frame": {"Description": "frame number of the first sample in the capture"},
    "trial_label": {"Description": "the trial's label in the lab"},
    "grasp_type": {"Description": f"the grasp, a number of the Feix taxonomy (1 to {FEIX_GRASPS})"},
    "object": {"Description": "the object grasped"},
    "repetition": {"Description": "which repetition of its task the trial is, from 1"},
}
DERIVED_SCANS_SIDECAR = {
    "side": {"Description": "processing option, the hand: auto (detected), right or left"},
    "cmc34": {
        "Description": "processing option, CMC3/CMC4 markers: auto (measured when present), "
        "measured or interpolate"
    },
    "max_gap": {
        "Description": "processing option: the longest marker gap filled by a spline",
        "Units": "frames",
    },
    "lowpass_hz": {
        "Description": "processing option: cut-off of the 4th-order zero-lag Butterworth "
        "filter on the marker trajectories; n/a: no filter",
        "Units": "Hz",
    },
    "profile": {"Description": "processing option: the marker-set profile; n/a: the default"},
}


class SessionFacts(NamedTuple):
    """One session as its recordings give it: the lab's code, date and protocol."""

    code: str
    date: str
    protocol: str

    @classmethod
    def of(cls, rec: Recording) -> SessionFacts:
        return cls(rec.session, rec.session_date, rec.protocol)


def check(rec: Recording, stem: str) -> None:
    """Refuse trial and session values that cannot be written (naming the recording)."""
    grasp, repetition = rec.grasp_type, rec.repetition
    if grasp is not None and not (isinstance(grasp, int) and 1 <= grasp <= FEIX_GRASPS):
        raise KinematicsInputError(
            f"{stem}: grasp type {grasp!r}, expected a Feix number 1 to {FEIX_GRASPS} or None"
        )
    if repetition is not None and not (isinstance(repetition, int) and repetition >= 1):
        raise KinematicsInputError(f"{stem}: repetition {repetition!r}, expected 1 or more")
    if rec.session_date:
        _date(rec.session_date, stem)
    if rec.cmc34 not in CMC34:
        raise KinematicsInputError(
            f"{stem}: cmc34 {rec.cmc34!r}, expected 'measured', 'interpolated' or empty"
        )
    if rec.options is not None and (wrong := problems(rec.options)):
        raise KinematicsInputError(f"{stem}: {' '.join(wrong)}")


def _date(text: str, where: str) -> str:
    try:
        return dt.date.fromisoformat(text).isoformat()
    except ValueError:
        raise KinematicsInputError(f"{where}: date {text!r}, expected YYYY-MM-DD") from None


def _int(value: int | None) -> str:
    return "n/a" if value is None else str(value)


def scan_row(rec: Recording, filename: str) -> tuple[str, ...]:
    """The raw ``scans.tsv`` row of ``rec`` (columns :data:`SCAN_COLUMNS`)."""
    return (
        filename,
        rec.role,
        rec.side,
        CMC34[rec.cmc34],
        str(rec.first_frame),
        tables.cell(rec.label),
        _int(rec.grasp_type),
        tables.cell(rec.object_name),
        _int(rec.repetition),
    )


def derived_scan_row(rec: Recording, filename: str) -> tuple[str, ...]:
    """The derivative's ``scans.tsv`` row of ``rec`` (columns :data:`DERIVED_SCAN_COLUMNS`)."""
    if rec.options is None:
        return (filename, *("n/a" for _ in OPTIONS))
    values = rec.options.values()
    return (filename, *("n/a" if values[o.name] is None else str(values[o.name]) for o in OPTIONS))


def write_sessions(folder: Path, sub: str, sessions: Mapping[str, SessionFacts]) -> list[Path]:
    """A subject's ``sessions.tsv`` (one row per session label, sorted) and its sidecar."""
    rows = [
        (
            f"ses-{label}",
            tables.code_cell(code, "session code"),
            date or "n/a",
            tables.cell(protocol),
        )
        for label, (code, date, protocol) in sorted(sessions.items())
    ]
    return [
        tables.tsv(folder / f"sub-{sub}_sessions.tsv", SESSION_COLUMNS, rows),
        tables.write_json(folder / f"sub-{sub}_sessions.json", _SESSION_SIDECAR),
    ]


def write_sidecar(root: Path, *, derived: bool = False) -> Path:
    """``scans.json`` at the root of the raw or derivative dataset."""
    return tables.write_json(
        root / "scans.json", DERIVED_SCANS_SIDECAR if derived else SCANS_SIDECAR
    )


def write_scans(
    folder: Path, sub: str, ses: str, rows: list[tuple[str, ...]], *, derived: bool = False
) -> Path:
    columns = DERIVED_SCAN_COLUMNS if derived else SCAN_COLUMNS
    return tables.tsv(folder / f"sub-{sub}_ses-{ses}_scans.tsv", columns, sorted(rows))


# --- reading ---------------------------------------------------------------------------------


def session_facts(row: Mapping[str, str], where: str) -> tuple[str, str]:
    """``(date, protocol)`` of a ``sessions.tsv`` row; ``""`` where not recorded."""
    date = row.get("date", "n/a")
    return ("" if date == "n/a" else _date(date, where)), _text(row.get("protocol", "n/a"))


def _text(value: str) -> str:
    return "" if value == "n/a" else value


def _whole(row: Mapping[str, str], column: str, where: str) -> int | None:
    value = row.get(column, "n/a")
    if value == "n/a":
        return None
    try:
        return int(value)
    except ValueError:
        raise KinematicsInputError(
            f"{where}: {column} {value!r}, expected a whole number or n/a"
        ) from None


class TrialFields(NamedTuple):
    """The trial's values of a raw ``scans.tsv`` row, named as :class:`Recording` fields."""

    label: str
    grasp_type: int | None
    object_name: str
    repetition: int | None


def trial_fields(row: Mapping[str, str], where: str) -> TrialFields:
    """The trial's values of a raw ``scans.tsv`` row (``where`` names it in messages)."""
    return TrialFields(
        label=_text(row["trial_label"]),
        grasp_type=_whole(row, "grasp_type", where),
        object_name=_text(row.get("object", "n/a")),
        repetition=_whole(row, "repetition", where),
    )


def options_of(row: Mapping[str, str], where: str) -> ProcessOptions | None:
    """The processing options of a derivative ``scans.tsv`` row; None when not recorded."""
    if all(row.get(o.name, "n/a") == "n/a" for o in OPTIONS):
        return None
    values: dict[str, object] = {}
    for o in OPTIONS:
        text = row.get(o.name, "n/a")
        if text == "n/a":
            continue
        if o.kind == "frames":
            values[o.name] = _whole(row, o.name, where)
        elif o.kind == "hertz":
            try:
                values[o.name] = float(text)
            except ValueError:
                raise KinematicsInputError(
                    f"{where}: {o.name} {text!r}, expected a number of Hz or n/a"
                ) from None
        else:
            values[o.name] = text
    options = ProcessOptions.from_values(values)
    if wrong := problems(options):
        raise KinematicsInputError(f"{where}: {' '.join(wrong)}")
    return options
