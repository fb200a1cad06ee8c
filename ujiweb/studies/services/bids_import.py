"""Importing a Motion-BIDS tree written by :mod:`kinematics.bids` (a dataset version's
``bids.zip``) into a lab: its subjects, sessions and trials, uploaded as a user would.

Each session of the tree becomes one :func:`submit_session` call: its Ref1, Ref2 and task
recordings are written as TRC files (markers in mm as the tree holds them, the original frame
numbers) and uploaded, checked and stored exactly as through the upload form; a processing
run is queued with the options the tree's derivative records for the session's angles (side
and CMC3/CMC4 as the session resolved them, the maximum gap, the low-pass cut-off, the
marker-set profile). The subject comes from ``participants.tsv`` (code, sex, age, handedness,
hand length and breadth), the session's date and protocol from ``sessions.tsv``, each
trial's label, grasp type, object and repetition from ``scans.tsv`` and its named events
from its ``_events.tsv``.

Importing twice creates nothing twice: a session whose every file (by SHA-256) is already
stored in a session of the same subject is skipped, named in the report. A subject code
already used in the lab is taken as the same subject when every value the tree gives for
it (sex, age, handedness, hand length and breadth) matches; otherwise its sessions are
refused naming the differences. Each session is stored in a transaction of its own, so a
refused session leaves the others imported.
"""

from __future__ import annotations

import datetime as dt
import itertools
import re
from collections.abc import Iterator
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from django.core.files import File
from django.db import transaction

from kinematics.bids import Participant, Recording
from kinematics.bids.captures import write_markers
from kinematics.bids.reader import iter_recording_files, read_description, read_participants
from kinematics.options import ProcessOptions
from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.events import services as events
from ujiweb.events.models import NAME_PATTERN, NAME_RULE
from ujiweb.labs.models import Lab
from ujiweb.problems import Problem, Refused
from ujiweb.studies import files
from ujiweb.studies.models import Handedness, Session, Sex, Subject
from ujiweb.studies.selectors import holding_files
from ujiweb.studies.services.subjects import SubjectSpec
from ujiweb.studies.services.submission import submit_session
from ujiweb.studies.services.upload_checks import TrialUpload

_SEX = {"F": Sex.FEMALE.value, "M": Sex.MALE.value, "O": Sex.OTHER.value}
_HANDEDNESS = {
    "R": Handedness.RIGHT.value,
    "L": Handedness.LEFT.value,
    "A": Handedness.AMBIDEXTROUS.value,
}
_CMC34 = {"measured": "measured", "interpolated": "interpolate", "": "auto"}


@dataclass(frozen=True)
class SessionOutcome:
    """What became of one session of the tree: ``where`` names it (``sub-<sub> ses-<ses>``
    with the lab's codes), ``session`` is the stored one (new or already there)."""

    where: str
    session: Session | None = None
    message: str = ""
    problems: tuple[Problem, ...] = ()


@dataclass
class ImportReport:
    """The sessions imported, skipped (already stored) and refused, in the tree's order."""

    dataset: str
    imported: list[SessionOutcome] = field(default_factory=list)
    skipped: list[SessionOutcome] = field(default_factory=list)
    refused: list[SessionOutcome] = field(default_factory=list)


@dataclass(frozen=True)
class _Staged:
    """One recording of a session, without its arrays, and its TRC file."""

    rec: Recording
    path: Path


def import_tree(
    *, user, lab: Lab, root: Path, override_reason: str = "", via: str = "command"
) -> ImportReport:
    """Import the Motion-BIDS tree at ``root`` into ``lab`` as ``user`` (a contributor or
    manager of it); see the module docstring.

    Raises KinematicsInputError (naming the file) when the tree is not one
    :mod:`kinematics.bids` wrote, PermissionDenied when ``user`` may not upload in ``lab``;
    refusals of single sessions are in the report.
    """
    policy.require(user, Action.CONTRIBUTE, lab)
    info = read_description(root)
    participants = {p.code: p for p in read_participants(root)}
    report = ImportReport(dataset=info.name)
    for (code, session_code), recs in itertools.groupby(
        iter_recording_files(root), key=lambda pair: (pair[1].subject, pair[1].session)
    ):
        where = f"subject {code}, session {session_code}"
        with files.staging_dir() as directory:
            staged = [
                _Staged(_without_arrays(rec), write_markers(rec, directory / motion.name))
                for motion, rec in _named(recs)
            ]
            outcome = _import_session(
                user, lab, participants[code], staged, where, override_reason, via
            )
        if outcome.problems:
            report.refused.append(outcome)
        elif outcome.message:
            report.skipped.append(outcome)
        else:
            report.imported.append(outcome)
    return report


def _named(pairs) -> Iterator[tuple[Path, Recording]]:
    for motion, rec in pairs:
        yield motion.with_name(motion.name.removesuffix("_motion.tsv") + ".trc"), rec


def _without_arrays(rec: Recording) -> Recording:
    # what is kept of a recording once its markers are on disk: its metadata
    n = rec.n_frames
    return replace(
        rec,
        positions=np.zeros((n, 0, 3)),
        marker_names=(),
        angles=np.zeros((0, 0)),
        filled=np.zeros((0, 0), bool),
        angle_names=(),
        quality_flags=np.zeros(0, np.uint8),
    )


def _import_session(
    user,
    lab: Lab,
    participant: Participant,
    staged: list[_Staged],
    where: str,
    override_reason: str,
    via: str,
) -> SessionOutcome:
    by_role: dict[str, list[_Staged]] = {"ref1": [], "ref2": [], "task": []}
    for s in staged:
        by_role[s.rec.role].append(s)
    if len(by_role["ref1"]) != 1 or len(by_role["ref2"]) != 1 or not by_role["task"]:
        counts = ", ".join(f"{len(v)} {k}" for k, v in by_role.items())
        return _refused(
            where, f"{counts} recordings; expected one Ref1, one Ref2 and at least one task"
        )
    (ref1,), (ref2,), tasks = by_role["ref1"], by_role["ref2"], by_role["task"]
    first = tasks[0].rec
    if not first.session_date:
        return _refused(where, "sessions.tsv gives no date; expected YYYY-MM-DD")
    spec = _subject_spec(participant)
    subject = Subject.objects.filter(lab=lab, code=spec.code).first()
    if subject is not None:
        if differences := _differences(subject, spec):
            return _refused(
                where,
                f"subject {spec.code} of {lab.name} has {'; '.join(differences)}; expected the "
                "same values for the same code (or import into another lab)",
            )
        digests = [files.digest_of(s.path)[1] for s in staged]
        earlier = holding_files(Session.objects.filter(subject=subject), digests).first()
        if earlier is not None:
            return SessionOutcome(
                where,
                earlier,
                message=f"already stored as session {earlier.public_id} of "
                f"{earlier.date:%Y-%m-%d}: skipped",
            )
    for t in tasks:
        if wrong := [e.name for e in t.rec.events if not re.fullmatch(NAME_PATTERN, e.name)]:
            return _refused(where, f"{t.path.name}: events {wrong}; each must be {NAME_RULE}")
    options = _options(first)
    with ExitStack() as stack:
        up1, up2, *ups = _opened(stack, [ref1, ref2, *tasks])
        uploads = [
            TrialUpload(
                file=up,
                label=t.rec.label or t.rec.task,
                grasp_type=t.rec.grasp_type,
                object_name=t.rec.object_name,
                repetition=t.rec.repetition or 1,
            )
            for t, up in zip(tasks, ups, strict=True)
        ]
        stored: list[str] = []
        try:
            with transaction.atomic():
                session = submit_session(
                    user=user,
                    lab=lab,
                    subject=subject or spec,
                    date=dt.date.fromisoformat(first.session_date),
                    ref1=up1,
                    ref2=up2,
                    trials=uploads,
                    options=options,
                    protocol=first.protocol,
                    override_reason=override_reason,
                    via=via,
                )
                stored = [f.file.name for f in session.files.all()]
                _set_events(user, session, tasks)
        except Refused as refused:
            files.delete_quietly(stored)  # the session's rows are rolled back: its files too
            return SessionOutcome(where, problems=tuple(refused.problems))
    return SessionOutcome(where, session)


def _refused(where: str, message: str) -> SessionOutcome:
    return SessionOutcome(where, problems=(Problem("", "", message),))


def _subject_spec(p: Participant) -> SubjectSpec:
    return SubjectSpec(
        code=p.code,
        sex=_SEX.get(p.sex, Sex.UNSPECIFIED.value),
        age_years=None if p.age_years is None else round(p.age_years),
        handedness=_HANDEDNESS.get(p.handedness, Handedness.UNSPECIFIED.value),
        hand_length_mm=p.hand_length_mm,
        hand_breadth_mm=p.hand_breadth_mm,
    )


def _differences(subject: Subject, spec: SubjectSpec) -> list[str]:
    """The values of ``spec`` (those the tree gives) that ``subject`` holds otherwise."""
    out = []
    for name in ("sex", "age_years", "handedness", "hand_length_mm", "hand_breadth_mm"):
        given, stored = getattr(spec, name), getattr(subject, name)
        if given in (None, Sex.UNSPECIFIED, Handedness.UNSPECIFIED):
            continue
        if name == "age_years" and stored is None:
            continue  # a birth year instead: the tree's age came from it
        if given != stored:
            out.append(f"{name} {stored!r} where the tree gives {given!r}")
    return out


def _options(rec: Recording) -> ProcessOptions:
    """The options the tree's angles were computed with, the side and CMC3/CMC4 mode as the
    session resolved them (the tree's markers carry no side prefix to detect it from)."""
    recorded = rec.options or ProcessOptions()
    return replace(recorded, side=rec.side, cmc34=_CMC34.get(rec.cmc34, "auto"))


def _opened(stack: ExitStack, staged: list[_Staged]) -> list[File]:
    """The staged TRC files opened as uploads, closed with ``stack``."""
    return [File(stack.enter_context(s.path.open("rb")), name=s.path.name) for s in staged]


def _set_events(user, session: Session, tasks: list[_Staged]) -> None:
    """Each trial's named events, as frame numbers of its capture (the tree counts them from
    the first sample)."""
    for trial, t in zip(session.trials.order_by("position"), tasks, strict=True):
        if t.rec.events:
            named = {e.name: t.rec.first_frame + e.frame for e in t.rec.events}
            events.set_events(user=user, trial=trial, events=named)
