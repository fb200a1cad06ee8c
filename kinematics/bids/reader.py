"""Read a Motion-BIDS tree written by :func:`kinematics.bids.write_bids` back into its
dataset description, participants and recordings.

The original codes come from the tree's own mapping (``participants.tsv``'s ``code``,
``sessions.tsv``'s ``session_code``, ``TaskName``), never from undoing a label. Positions
and angles come back at the precision written (4 decimals); NaN where ``n/a`` was written.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

from kinematics.bids import scans as session_tables
from kinematics.bids import tables
from kinematics.bids.labels import bids_label
from kinematics.bids.model import (
    METHOD_REFERENCES,
    Author,
    DatasetInfo,
    Event,
    Participant,
    Recording,
)
from kinematics.errors import KinematicsInputError
from kinematics.io import fastparse

__all__ = ["iter_recording_files", "iter_recordings", "read_bids"]

_SEX = {v: k for k, v in tables.SEX.items()}
_HANDEDNESS = {v: k for k, v in tables.HANDEDNESS.items()}


def read_bids(root: str | Path) -> tuple[DatasetInfo, list[Participant], list[Recording]]:
    """The dataset, its participants and all its recordings (see :func:`iter_recordings`
    to take the recordings one at a time)."""
    info, participants = read_description(root), read_participants(root)
    return info, participants, list(iter_recordings(root))


def _tsv(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        raise KinematicsInputError(f"{path}: missing; expected a BIDS tree written by this library")
    lines = path.read_text(encoding="utf-8").splitlines()
    if not lines:
        raise KinematicsInputError(f"{path}: empty; expected a header line")
    header = lines[0].split("\t")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        cells = line.split("\t")
        if len(cells) != len(header):
            raise KinematicsInputError(
                f"{path.name} line {number}: {len(cells)} cells, expected {len(header)}"
            )
        rows.append(dict(zip(header, cells, strict=True)))
    return rows


def _json(path: Path) -> dict[str, object]:
    try:
        content = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise KinematicsInputError(f"{path}: missing; expected a BIDS JSON sidecar") from None
    except json.JSONDecodeError as exc:
        raise KinematicsInputError(f"{path.name} line {exc.lineno}: not JSON ({exc.msg})") from None
    if not isinstance(content, dict):
        raise KinematicsInputError(f"{path.name}: expected a JSON object")
    return content


def _text(value: str) -> str:
    return "" if value == "n/a" else value


def _float(value: str, where: str) -> float | None:
    if value == "n/a":
        return None
    try:
        return float(value)
    except ValueError:
        raise KinematicsInputError(f"{where}: {value!r}, expected a number or n/a") from None


def read_description(root: str | Path) -> DatasetInfo:
    """The :class:`DatasetInfo` of the tree at ``root``."""
    base = Path(root)
    path = base / "dataset_description.json"
    if not path.is_file():
        raise KinematicsInputError(
            f"{base}: no dataset_description.json; expected the root of a BIDS tree"
        )
    d = _json(path)
    makers = [g.get("Name") for g in d.get("GeneratedBy", []) if isinstance(g, dict)]  # type: ignore[attr-defined]
    if tables.PIPELINE_NAME not in makers:
        raise KinematicsInputError(
            f"{path}: GeneratedBy names {makers or 'no program'}, expected "
            f"{tables.PIPELINE_NAME!r}; only trees written by kinematics.bids (a dataset "
            "version's bids.zip) can be read back"
        )
    refs = list(d.get("ReferencesAndLinks", []))  # type: ignore[call-overload]
    if refs[: len(METHOD_REFERENCES)] == list(METHOD_REFERENCES):
        refs = refs[len(METHOD_REFERENCES) :]
    authors = tuple(
        Author(name=a["Name"], affiliation=a.get("Affiliation", ""), orcid=a.get("ORCID", ""))
        for a in d.get("AuthorsDetail", [])  # type: ignore[attr-defined]
    ) or tuple(Author(name=n) for n in d.get("Authors", []))  # type: ignore[attr-defined]
    generated = (d.get("GeneratedBy") or [{}])[0]  # type: ignore[index]
    doi = str(d.get("DatasetDOI", ""))
    notice = str(d.get("WithdrawnNotice", ""))
    readme = (base / "README").read_text(encoding="utf-8").rstrip("\n")
    for tail in (tables.README_LAYOUT["raw"], notice):
        if tail and readme.endswith("\n\n" + tail):
            readme = readme[: -len(tail) - 2]
    readme = readme.removeprefix(f"{d['Name']}\n\n")
    changes = (base / "CHANGES").read_text(encoding="utf-8").rstrip("\n")
    return DatasetInfo(
        name=str(d["Name"]),
        licence_spdx=str(d.get("License", "")),
        authors=authors,
        how_to_acknowledge=str(d.get("HowToAcknowledge", "")),
        references_and_links=tuple(refs),
        code_version=str(generated.get("Version", "")),
        readme=readme,
        changes=changes,
        funding=tuple(d.get("Funding", [])),  # type: ignore[arg-type]
        ethics=tuple(d.get("EthicsApprovals", [])),  # type: ignore[arg-type]
        keywords=tuple(d.get("Keywords", [])),  # type: ignore[arg-type]
        doi=doi.removeprefix("doi:"),
        version=str(d.get("DatasetVersion", "")),
        release_date=str(d.get("ReleaseDate", "")),
        withdrawn_notice=notice,
        acknowledgements=str(d.get("Acknowledgements", "")),
    )


def read_participants(root: str | Path) -> list[Participant]:
    """``participants.tsv`` as :class:`Participant` rows, in the file's order."""
    path = Path(root) / "participants.tsv"
    out = []
    for line, row in enumerate(_tsv(path), start=2):
        where = f"participants.tsv line {line}"
        out.append(
            Participant(
                code=row["code"],
                sex=_SEX.get(row["sex"], ""),
                age_years=_float(row["age"], where),
                handedness=_HANDEDNESS.get(row["handedness"], ""),
                hand_length_mm=_float(row["hand_length"], where),
                hand_breadth_mm=_float(row["hand_breadth"], where),
            )
        )
    return out


def _matrix(path: Path, n_columns: int) -> np.ndarray:
    """A headerless TSV of numbers (``n/a`` is NaN), shape (n_rows, n_columns)."""
    # n/a becomes an empty cell, which the parser reads as NaN
    data = path.read_bytes().replace(b"n/a", b"")
    try:
        return fastparse.parse_rows(
            fastparse.PaddedText.of(data), 0, len(data), n_columns, sep=b"\t"
        )
    except fastparse.RowLengthError as exc:
        raise KinematicsInputError(
            f"{path.name} line {exc.row + 1}: {exc.found} values, expected {n_columns}, one "
            "per channel of its _channels.tsv"
        ) from None
    except fastparse.CellError as exc:
        raise KinematicsInputError(
            f"{path.name} line {exc.row + 1}, column {exc.column + 1}: {exc.text!r}, "
            "expected a number or n/a"
        ) from None


def iter_recordings(root: str | Path) -> Iterator[Recording]:
    """Every recording of the tree, one at a time, by subject, session and file name."""
    for _, rec in iter_recording_files(root):
        yield rec


def iter_recording_files(root: str | Path) -> Iterator[tuple[Path, Recording]]:
    """As :func:`iter_recordings`, each with its raw ``_motion.tsv`` relative to ``root``."""
    base = Path(root)
    subjects = {f"sub-{bids_label(p.code)}": p.code for p in read_participants(base)}
    derived = base / "derivatives" / tables.PIPELINE_NAME
    for sub_id in sorted(subjects):
        sub_dir = base / sub_id
        sessions_tsv = sub_dir / f"{sub_id}_sessions.tsv"
        sessions = {
            r["session_id"]: (
                r["session_code"],
                *session_tables.session_facts(r, f"{sessions_tsv.name} line {line}"),
            )
            for line, r in enumerate(_tsv(sessions_tsv), start=2)
        }
        for ses_id in sorted(sessions):
            ses_dir = sub_dir / ses_id
            scans = ses_dir / f"{sub_id}_{ses_id}_scans.tsv"
            derived_scans = derived / scans.relative_to(base)
            options = {
                row["filename"]: session_tables.options_of(
                    row, f"{derived_scans.name} line {line} (derivatives)"
                )
                for line, row in enumerate(
                    _tsv(derived_scans) if derived_scans.is_file() else [], start=2
                )
            }
            for line, scan in enumerate(_tsv(scans), start=2):
                code, date, protocol = sessions[ses_id]
                try:
                    rec = _recording(base, derived, ses_dir, scan, subjects[sub_id], code)
                    rec = replace(
                        rec,
                        **session_tables.trial_fields(scan, f"{scans.name} line {line}")._asdict(),
                        session_date=date,
                        protocol=protocol,
                        options=options.get(scan["filename"]),
                    )
                except KeyError as exc:
                    raise KinematicsInputError(
                        f"{scans.name} ({scan.get('filename', '?')}): no {exc.args[0]!r} column "
                        "or key where expected; expected a tree written by this library"
                    ) from None
                yield (ses_dir / scan["filename"]).relative_to(base), rec


def _recording(
    base: Path, derived: Path, ses_dir: Path, scan: dict[str, str], subject: str, session: str
) -> Recording:
    motion = ses_dir / scan["filename"]
    stem = motion.name.removesuffix("_motion.tsv")
    sidecar = _json(motion.with_name(f"{stem}_motion.json"))
    channels = _tsv(motion.with_name(f"{stem}_channels.tsv"))
    rate = float(sidecar["SamplingFrequency"])  # type: ignore[arg-type]
    xyz = _matrix(motion, len(channels))
    markers = tuple(c["tracked_point"] for c in channels[::3])
    run = next((int(p[4:]) for p in stem.split("_") if p.startswith("run-")), None)
    events_path = motion.with_name(f"{tables.events_stem(stem)}_events.tsv")
    events = tuple(
        Event(name=_text(e["trial_type"]), frame=int(e["sample"]))
        for e in (_tsv(events_path) if events_path.is_file() else [])
    )
    rec = Recording(
        subject=subject,
        session=session,
        task=str(sidecar["TaskName"]),
        run=run,
        tracking_system=str(sidecar["TrackingSystemName"]),
        sampling_hz=rate,
        marker_names=markers,
        positions=xyz.reshape(xyz.shape[0], len(markers), 3),
        events=events,
        side=scan["hand"],
        cmc34=_text(scan["cmc34"]),
        manufacturer=str(sidecar.get("Manufacturer", "")),
        first_frame=int(scan["first_frame"]),
        role=scan["role"],
    )
    derived_motion = derived / motion.relative_to(base)
    if not derived_motion.is_file():
        return rec
    dchannels = _tsv(derived_motion.with_name(f"{stem}_channels.tsv"))
    table = _matrix(derived_motion, len(dchannels))
    k = sum(1 for c in dchannels if c["type"] == "JNTANG")
    names = tuple(c["name"] for c in dchannels[:k])
    return replace(
        rec,
        angle_names=names,
        angles=np.ascontiguousarray(table[:, :k]),
        filled=table[:, k : 2 * k] > 0.5,
        quality_flags=table[:, 2 * k].astype(np.uint8),
        angle_descriptions=tuple(c["description"] for c in dchannels[:k]),
    )
