"""The small files of a Motion-BIDS tree: descriptions, participants, channels and events
(sessions and scans: :mod:`kinematics.bids.scans`). Each is written from the values given,
in a fixed order, so identical input gives identical bytes. (The large ``_motion.tsv`` files
are the writer's.)

BIDS TSV files have no quoting: a tab or a line break inside a free-text cell (a trial's
label, a description) is written as a space. Codes that name things (subjects, sessions,
tasks) must not hold them: they are refused.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from kinematics import angles as angle_dictionary
from kinematics.bids.model import METHOD_REFERENCES, DatasetInfo, Participant, Recording
from kinematics.errors import KinematicsInputError

PIPELINE_NAME = "ujihand"
PIPELINE_DESCRIPTION = (
    "UJI-Hand model: 25 anatomical hand angles from homogeneous transformation matrices, "
    "reference-compensated, ZXY Euler angles, with the Vicon Upper Limb arm angles"
)

#: How the extra (MISC) channels of a derived _motion.tsv are to be read.
EXTRA_CHANNELS: dict[str, str] = {
    "<angle>_filled": (
        "1 where the angle of the same name uses a gap-filled (interpolated) marker sample, "
        "0 where every marker it uses was measured"
    ),
    "quality_flag": (
        "per-frame quality bits, added up: 1 segment length off its reference, 2 two markers "
        "exchanged by the labeller, 4 ghost or jumping marker, 8 an angle beyond its "
        "physiological range; 0 nothing found"
    ),
}

SEX = {"F": "female", "M": "male", "O": "other"}
HANDEDNESS = {"R": "right", "L": "left", "A": "ambidextrous"}


def cell(text: str) -> str:
    """A free-text TSV cell: tabs and line breaks become spaces, empty text ``n/a``."""
    cleaned = " ".join(text.replace("\t", " ").splitlines())
    return cleaned if cleaned else "n/a"


def code_cell(text: str, what: str) -> str:
    """A code's TSV cell, written exactly; one with a tab or a line break is refused."""
    if not text or any(c in text for c in "\t\r\n") or text == "n/a":
        raise KinematicsInputError(
            f"{what} {text!r}: expected a non-empty code without tabs or line breaks"
        )
    return text


def _number(value: float | None) -> str:
    return "n/a" if value is None else repr(round(float(value), 6))


def tsv(path: Path, header: Sequence[str], rows: Sequence[Sequence[str]]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["\t".join(header), *("\t".join(row) for row in rows)]
    path.write_bytes(("\n".join(lines) + "\n").encode("utf-8"))
    return path


def write_json(path: Path, content: Mapping[str, object]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(content, indent=2, sort_keys=True, ensure_ascii=False) + "\n"
    path.write_bytes(text.encode("utf-8"))
    return path


def write_description(root: Path, info: DatasetInfo, bids_version: str, kind: str) -> list[Path]:
    """``dataset_description.json``, ``README`` and (raw) ``CHANGES`` of ``root``."""
    generated = {"Name": PIPELINE_NAME, "Description": PIPELINE_DESCRIPTION}
    if info.code_version:
        generated["Version"] = info.code_version
    content: dict[str, object] = {
        "Name": info.name if kind == "raw" else f"{info.name}: UJI-Hand joint angles",
        "BIDSVersion": bids_version,
        "DatasetType": kind,
        "License": info.licence_spdx,
        "Authors": [a.name for a in info.authors],
        "HowToAcknowledge": info.how_to_acknowledge,
        "ReferencesAndLinks": [*METHOD_REFERENCES, *info.references_and_links],
        "GeneratedBy": [generated],
        "Funding": list(info.funding),
        "EthicsApprovals": list(info.ethics),
        "Keywords": list(info.keywords),
        "Acknowledgements": info.acknowledgements,
        "AuthorsDetail": [
            {"Name": a.name, "Affiliation": a.affiliation, "ORCID": a.orcid} for a in info.authors
        ],
        "DatasetVersion": info.version,
        "ReleaseDate": info.release_date,
        "WithdrawnNotice": info.withdrawn_notice,
    }
    if info.doi:
        content["DatasetDOI"] = f"doi:{info.doi}"
    if kind == "derivative" and info.doi:
        # the validator wants a URI here; the raw data's only one is the DOI
        content["SourceDatasets"] = [{"DOI": f"doi:{info.doi}", "Version": info.version}]
    content = {k: v for k, v in content.items() if v not in ("", [])}
    paths = [write_json(root / "dataset_description.json", content)]
    paths.append(_text(root / "README", _readme(info, kind)))
    if kind == "raw":
        paths.append(_text(root / "CHANGES", _changes(info)))
    return paths


def _text(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes((text.rstrip("\n") + "\n").encode("utf-8"))
    return path


#: The last paragraph of every README: what the files hold, with units and signs.
README_LAYOUT = {
    "raw": (
        "Files: marker positions in sub-*/ses-*/motion/*_motion.tsv, one POS channel per "
        "marker and axis (x, y, z) in millimetres in the lab frame of the capture system, "
        "n/a where the marker was not seen; the channels are listed in the matching "
        "_channels.tsv. Events (onset in seconds from the first sample) are in _events.tsv. "
        "participants.tsv maps each BIDS subject label to the lab's code; sessions.tsv and "
        "TaskName in _motion.json do the same for sessions and tasks. Joint angles are in "
        "derivatives/ujihand."
    ),
    "derivative": (
        "Files: joint angles of the UJI-Hand model computed from the raw marker positions, "
        "one JNTANG channel per angle in degrees (n/a where not computed); each channel's "
        "meaning and sign convention is in the description column of its _channels.tsv. "
        + " ".join(f"{k}: {v}." for k, v in EXTRA_CHANNELS.items())
    ),
}


def _readme(info: DatasetInfo, kind: str) -> str:
    if kind == "derivative":
        parts = [f"{info.name}: joint angles"]
    else:
        parts = [info.name, info.readme or "Hand and upper-limb kinematics."]
    if info.withdrawn_notice:
        parts.append(info.withdrawn_notice)
    parts.append(README_LAYOUT[kind])
    return "\n\n".join(parts)


def _changes(info: DatasetInfo) -> str:
    if info.changes:
        return info.changes
    head = f"{info.version or '1'} {info.release_date}".rstrip()
    lines = [head, "  - Version exported as Motion-BIDS."]
    if info.withdrawn_notice:
        lines.append(f"  - {info.withdrawn_notice}")
    return "\n".join(lines)


PARTICIPANT_COLUMNS = (
    "participant_id", "code", "sex", "age", "handedness", "hand_length", "hand_breadth",
)  # fmt: skip


def check_participant(p: Participant) -> None:
    """Refuse a participant whose code, sex or handedness cannot be written."""
    code_cell(p.code, "subject code")
    if p.sex not in ("", *SEX) or p.handedness not in ("", *HANDEDNESS):
        raise KinematicsInputError(
            f"participant {p.code!r}: sex {p.sex!r} and handedness {p.handedness!r}, "
            f"expected sex one of {sorted(SEX)} or empty, handedness one of "
            f"{sorted(HANDEDNESS)} or empty"
        )


def write_participants(root: Path, rows: Sequence[tuple[str, Participant]]) -> list[Path]:
    """``participants.tsv`` (one row per ``(label, participant)``, in the order given)."""
    table = [
        (
            f"sub-{label}",
            code_cell(p.code, "subject code"),
            SEX[p.sex] if p.sex else "n/a",
            _number(p.age_years),
            HANDEDNESS[p.handedness] if p.handedness else "n/a",
            _number(p.hand_length_mm),
            _number(p.hand_breadth_mm),
        )
        for label, p in rows
    ]
    return [tsv(root / "participants.tsv", PARTICIPANT_COLUMNS, table)]


def write_sidecars(root: Path) -> list[Path]:
    """``participants.json``: the columns of ``participants.tsv``."""
    participants = {
        "code": {"Description": "the subject's code in the lab (the label mapping)"},
        "sex": {
            "Description": "sex of the participant",
            "Levels": {v: v for v in SEX.values()},
        },
        "age": {"Description": "age of the participant", "Units": "year"},
        "handedness": {
            "Description": "dominant hand",
            "Levels": {v: v for v in HANDEDNESS.values()},
        },
        "hand_length": {
            "Description": "hand length, distal wrist crease to the tip of the middle finger",
            "Units": "mm",
        },
        "hand_breadth": {
            "Description": "hand breadth across the metacarpal heads 2 to 5",
            "Units": "mm",
        },
    }
    return [write_json(root / "participants.json", participants)]


CHANNEL_COLUMNS = ("name", "component", "type", "tracked_point", "units", "description")


def write_channels(path: Path, rows: Sequence[tuple[str, ...]]) -> Path:
    return tsv(path, CHANNEL_COLUMNS, rows)


def position_channels(rec: Recording) -> list[tuple[str, ...]]:
    """Three POS channels per marker: x, y, z in mm, lab frame."""
    return [
        (f"{cell(m)}_{c}", c, "POS", cell(m), "mm", f"marker {cell(m)}, {c} in the lab frame")
        for m in rec.marker_names
        for c in "xyz"
    ]


def angle_description(name: str) -> str:
    """Meaning and sign of an angle of the dictionary."""
    a = angle_dictionary.BY_NAME[name]
    if a.kind == "arm":
        return f"{a.label} (Vicon Upper Limb output {a.axis}), degrees; {a.sign}"
    return (
        f"{a.label}: rotation about {a.axis} of {a.distal} relative to {a.proximal}, away "
        f"from {a.reference}, degrees; {a.sign}"
    )


def angle_channels(rec: Recording) -> list[tuple[str, ...]]:
    """One JNTANG channel per angle, a MISC fill channel per angle and the quality flags."""
    described = rec.angle_descriptions or tuple(angle_description(a) for a in rec.angle_names)
    joints = [
        angle_dictionary.BY_NAME[a].joint if a in angle_dictionary.BY_NAME else a
        for a in rec.angle_names
    ]
    rows: list[tuple[str, ...]] = [
        (cell(a), "n/a", "JNTANG", cell(j), "deg", cell(d))
        for a, j, d in zip(rec.angle_names, joints, described, strict=True)
    ]
    rows += [
        (f"{cell(a)}_filled", "n/a", "MISC", cell(j), "n/a", EXTRA_CHANNELS["<angle>_filled"])
        for a, j in zip(rec.angle_names, joints, strict=True)
    ]
    rows.append(("quality_flag", "n/a", "MISC", "n/a", "n/a", EXTRA_CHANNELS["quality_flag"]))
    return rows


def angle_channels_sidecar(rec: Recording) -> dict[str, object]:
    """``_channels.json`` of the derived angles: what the MISC channels hold."""
    misc = {f"{cell(a)}_filled": EXTRA_CHANNELS["<angle>_filled"] for a in rec.angle_names}
    misc["quality_flag"] = EXTRA_CHANNELS["quality_flag"]
    return {
        "name": {
            "Description": "channel name: an angle (JNTANG), or one of the MISC channels below",
            "Levels": misc,
        },
        "type": {
            "Description": "channel type",
            "Levels": {
                "JNTANG": "joint angle, degrees, sign as in the description column",
                "MISC": "gap-fill flag (0 or 1) of an angle, or the per-frame quality bits",
            },
        },
    }


_EVENT_SIDECAR = {
    "onset": {"Description": "time of the event from the first sample", "Units": "s"},
    "duration": {"Description": "0: every event is an instant", "Units": "s"},
    "trial_type": {"Description": "the event's name as given in the lab"},
    "sample": {"Description": "frame of the event, counted from the first sample (0)"},
}


def events_stem(stem: str) -> str:
    """The events file's stem: the recording's without ``tracksys`` (events are the task's)."""
    return "_".join(part for part in stem.split("_") if not part.startswith("tracksys-"))


EVENT_COLUMNS = ("onset", "duration", "trial_type", "sample")


def write_events(path: Path, rec: Recording) -> list[Path]:
    """Events as instants (onset ``frame / rate`` s, 6 decimals, duration 0) and their
    sidecar."""
    rows = [
        (f"{e.frame / rec.sampling_hz:.6f}", "0", cell(e.name), str(e.frame))
        for e in sorted(rec.events, key=lambda e: (e.frame, e.name))
    ]
    return [
        tsv(path, EVENT_COLUMNS, rows),
        write_json(
            path.with_name(path.name.replace("_events.tsv", "_events.json")), _EVENT_SIDECAR
        ),
    ]
