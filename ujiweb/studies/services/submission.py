"""Writes on subjects, sessions and trials.

:func:`submit_session` is the upload form in one call: it reads every file with the
kinematics readers and runs the library's pre-processing checks before anything is stored;
any problem raises :class:`UploadRejected` with one plain-language message per file, and
nothing is written or queued. Otherwise the files are stored as received, the session and
its trials are created and a processing run is queued when the transaction commits.
"""

from __future__ import annotations

import datetime as dt
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from django.core.files import File
from django.db import IntegrityError, transaction

from kinematics import pipeline
from kinematics.capture import Capture
from kinematics.errors import KinematicsInputError
from kinematics.pipeline import ProcessOptions
from ujiweb.labs import policy
from ujiweb.labs.models import Lab
from ujiweb.labs.policy import Action
from ujiweb.processing import services as processing
from ujiweb.processing.services import RunInProgress
from ujiweb.studies import files
from ujiweb.studies.models import (
    FEIX_GRASPS,
    Cmc34Mode,
    FileKind,
    Handedness,
    Session,
    Sex,
    Side,
    StoredFile,
    Subject,
    Trial,
)

log = logging.getLogger(__name__)

DEFAULT_OPTIONS = ProcessOptions()
MAX_NAME_LENGTH = 255  # StoredFile.original_name


# --- Inputs and problems --------------------------------------------------------------------


@dataclass(frozen=True)
class SubjectSpec:
    """A subject to create along with a session (the "create" branch of the form)."""

    code: str
    sex: str = Sex.UNSPECIFIED
    birth_year: int | None = None
    age_years: int | None = None
    handedness: str = Handedness.UNSPECIFIED
    hand_length_mm: float | None = None
    hand_breadth_mm: float | None = None
    notes: str = ""


@dataclass(frozen=True)
class TrialUpload:
    """One task file of the form with its labels."""

    file: File
    label: str = ""  # defaults to the file name without extension
    grasp_type: int | None = None  # Feix taxonomy number
    object_name: str = ""
    repetition: int = 1
    event_frame: int | None = None


@dataclass(frozen=True)
class UploadProblem:
    """One problem with the form, for display next to the field it concerns.

    ``field`` is ``"ref1"``, ``"ref2"``, ``"trials.<i>"`` (the i-th task, from 0),
    ``"subject"``, ``"options"`` or ``""`` for the whole session.
    """

    field: str
    file_name: str
    message: str


class UploadRejected(Exception):
    """The upload cannot be processed; nothing was stored or queued."""

    def __init__(self, problems: Sequence[UploadProblem]):
        self.problems = list(problems)
        super().__init__("; ".join(p.message for p in self.problems))

    def for_field(self, field: str) -> list[str]:
        return [p.message for p in self.problems if p.field == field]


# --- Subjects ---------------------------------------------------------------------------------

_SUBJECT_FIELDS = tuple(f.name for f in fields(SubjectSpec))


def subject_problems(spec: SubjectSpec) -> list[UploadProblem]:
    """What is wrong with ``spec`` (empty when nothing is)."""

    def p(message: str) -> UploadProblem:
        return UploadProblem("subject", "", message)

    out: list[UploadProblem] = []
    code = spec.code.strip()
    if not code:
        out.append(p("Give the subject a code (a pseudonym, not a name)."))
    elif len(code) > 64:
        out.append(p(f"The subject code is {len(code)} characters long; at most 64 are kept."))
    if spec.sex not in Sex.values:
        out.append(p(f"Sex must be one of {', '.join(Sex.values)}; got {spec.sex!r}."))
    if spec.handedness not in Handedness.values:
        out.append(
            p(f"Handedness must be one of {', '.join(Handedness.values)}; got {spec.handedness!r}.")
        )
    if spec.birth_year is not None and not 1900 <= spec.birth_year <= dt.date.today().year:
        out.append(p(f"The birth year {spec.birth_year} is not plausible."))
    if spec.age_years is not None and not 0 <= spec.age_years <= 130:
        out.append(p(f"The age {spec.age_years} is not plausible."))
    for name, label in (("hand_length_mm", "hand length"), ("hand_breadth_mm", "hand breadth")):
        value = getattr(spec, name)
        if value is not None and not 0 < value < 1000:
            out.append(
                p(f"The {label} must be in millimetres, above 0 and below 1000; got {value}.")
            )
    return out


def create_subject(*, user, lab: Lab, spec: SubjectSpec) -> Subject:
    """Create a subject in ``lab``; raises UploadRejected on bad fields or a taken code."""
    policy.require(user, Action.CONTRIBUTE, lab)
    problems = subject_problems(spec)
    if problems:
        raise UploadRejected(problems)
    try:
        with transaction.atomic():
            return _create_subject(user, lab, spec)
    except IntegrityError:
        raise UploadRejected([_code_taken(spec.code)]) from None


def update_subject(*, user, subject: Subject, **changes) -> Subject:
    """Change the fields of ``subject`` named in ``changes`` (those of SubjectSpec)."""
    policy.require(user, Action.CONTRIBUTE, subject)
    unknown = set(changes) - set(_SUBJECT_FIELDS)
    if unknown:
        raise TypeError(f"Unknown subject fields: {', '.join(sorted(unknown))}")
    current = SubjectSpec(**{name: getattr(subject, name) for name in _SUBJECT_FIELDS})
    spec = replace(current, **changes)
    problems = subject_problems(spec)
    if problems:
        raise UploadRejected(problems)
    for name in _SUBJECT_FIELDS:
        setattr(subject, name, getattr(spec, name))
    subject.code = spec.code.strip()
    try:
        with transaction.atomic():
            subject.save()
    except IntegrityError:
        raise UploadRejected([_code_taken(spec.code)]) from None
    return subject


def _create_subject(user, lab: Lab, spec: SubjectSpec) -> Subject:
    values = {name: getattr(spec, name) for name in _SUBJECT_FIELDS}
    values["code"] = spec.code.strip()
    return Subject.objects.create(lab=lab, created_by=user, **values)


def _code_taken(code: str) -> UploadProblem:
    return UploadProblem(
        "subject", "", f"A subject with code {code.strip()!r} already exists in this lab."
    )


# --- Options --------------------------------------------------------------------------------


def options_problems(options: ProcessOptions) -> list[UploadProblem]:
    def p(message: str) -> UploadProblem:
        return UploadProblem("options", "", message)

    out: list[UploadProblem] = []
    if options.side not in Side.values:
        out.append(p(f"The side must be one of {', '.join(Side.values)}; got {options.side!r}."))
    if options.cmc34 not in Cmc34Mode.values:
        out.append(
            p(
                f"The CMC3/CMC4 mode must be one of {', '.join(Cmc34Mode.values)}; "
                f"got {options.cmc34!r}."
            )
        )
    if not isinstance(options.max_gap, int) or options.max_gap < 0:
        out.append(
            p(
                f"The gap limit must be a whole number of frames, 0 or more; "
                f"got {options.max_gap!r}."
            )
        )
    if options.lowpass_hz is not None and not options.lowpass_hz > 0:
        out.append(p(f"The low-pass cut-off must be above 0 Hz; got {options.lowpass_hz}."))
    if options.profile and ("/" in options.profile or "\\" in options.profile):
        # A profile path would read a file on the worker's machine: only built-in names.
        out.append(p("Choose a built-in marker-set profile by name."))
    return out


# --- Checking files ---------------------------------------------------------------------------


@dataclass
class _Checked:
    """Staged and read files of one form, with the problems found."""

    staged: dict[str, files.StagedFile] = field(default_factory=dict)
    captures: dict[str, Capture] = field(default_factory=dict)
    problems: list[UploadProblem] = field(default_factory=list)


def parse_summary(capture: Capture) -> dict:
    """What the reader found, kept with the stored file and shown on the pages."""
    frames = capture.frames
    return {
        "format": capture.format,
        "rate_hz": float(capture.rate_hz),
        "n_frames": capture.n_frames,
        "first_frame": capture.first_frame,
        "last_frame": int(frames[-1]) if frames.size else None,
        "duration_s": (capture.n_frames / capture.rate_hz) if capture.rate_hz else None,
        "units": capture.units,
        "subjects": capture.subjects,
        "n_markers": len(capture.markers),
        "markers": [ch.name for ch in capture.markers],
        "n_model_outputs": len(capture.model_outputs),
    }


def _read(path: Path, name: str) -> Capture:
    try:
        return pipeline.read(path, name=name)
    except KinematicsInputError:
        raise
    except (ValueError, UnicodeError, OSError) as exc:
        # The readers promise KinematicsInputError; anything else from a reader on a user's
        # file still means "this file is not what we read", so say so plainly.
        log.warning("reader failed on %s: %r", name, exc)
        raise KinematicsInputError(
            f"{name}: could not be read as a Vicon CSV, C3D or TRC file."
        ) from exc


def _check(
    directory: Path,
    uploads: dict[str, File],
    options: ProcessOptions,
    *,
    fixed: dict[str, tuple[Path, str]] | None = None,
) -> _Checked:
    """Stage and read ``uploads`` (field -> file), then run the library's session checks.

    ``fixed`` holds already stored files of the session (field -> (local path, name)) that
    take part in the session check but are not staged again.
    """
    out = _Checked()
    max_bytes = _max_upload_bytes()
    for key, upload in uploads.items():
        staged = files.stage(upload, directory, prefix=key.replace(".", "-"))
        out.staged[key] = staged
        if len(staged.name) > MAX_NAME_LENGTH:
            out.problems.append(
                UploadProblem(
                    key,
                    staged.name[:80] + "…",
                    f"The file name is {len(staged.name)} characters long; rename the file to "
                    f"at most {MAX_NAME_LENGTH} characters.",
                )
            )
            continue
        if staged.size == 0:
            out.problems.append(UploadProblem(key, staged.name, f"{staged.name} is empty."))
            continue
        if staged.size > max_bytes:
            out.problems.append(
                UploadProblem(
                    key,
                    staged.name,
                    f"{staged.name} is {staged.size / 1e6:.0f} MB; files up to "
                    f"{max_bytes / 1e6:.0f} MB are accepted.",
                )
            )
            continue
        try:
            out.captures[key] = _read(staged.path, staged.name)
        except KinematicsInputError as exc:
            out.problems.append(UploadProblem(key, staged.name, str(exc)))
    for key, (path, name) in (fixed or {}).items():
        try:
            out.captures[key] = _read(path, name)
        except KinematicsInputError as exc:
            out.problems.append(UploadProblem(key, name, str(exc)))
    if out.problems:
        return out

    task_keys = sorted((k for k in out.captures if k.startswith("trials.")), key=_trial_index)
    try:
        problems = pipeline.check_session(
            out.captures["ref1"],
            out.captures["ref2"],
            [out.captures[k] for k in task_keys],
            options,
        )
    except KinematicsInputError as exc:
        problems = [pipeline.Problem(source="", message=str(exc))]
    names: dict[str, list[str]] = {}
    for key, capture in out.captures.items():
        names.setdefault(capture.source, []).append(key)
    for problem in problems:
        keys = names.get(problem.source) or ["options" if problem.source == "options" else ""]
        for key in keys:
            out.problems.append(UploadProblem(key, problem.source, problem.message))
    return out


def _trial_index(key: str) -> int:
    return int(key.split(".", 1)[1])


def _max_upload_bytes() -> int:
    from django.conf import settings

    return settings.UJIWEB_MAX_UPLOAD_BYTES


def _trial_problems(trials: Sequence[TrialUpload]) -> list[UploadProblem]:
    out: list[UploadProblem] = []
    if not trials:
        out.append(UploadProblem("", "", "Add at least one task file."))
    for i, t in enumerate(trials):
        key = f"trials.{i}"
        name = Path(t.file.name or "").name
        if t.grasp_type is not None and t.grasp_type not in FEIX_GRASPS:
            out.append(
                UploadProblem(
                    key,
                    name,
                    f"Grasp type {t.grasp_type} is not in the Feix taxonomy (1 to "
                    f"{len(FEIX_GRASPS)}).",
                )
            )
        if t.repetition < 1:
            out.append(UploadProblem(key, name, "The repetition number starts at 1."))
        if len(t.label) > 200:
            out.append(UploadProblem(key, name, "The task label is longer than 200 characters."))
    return out


def check_uploads(
    *,
    ref1: File,
    ref2: File,
    trials: Sequence[TrialUpload],
    options: ProcessOptions = DEFAULT_OPTIONS,
) -> list[UploadProblem]:
    """Every problem :func:`submit_session` would refuse these files for (nothing is stored)."""
    problems = options_problems(options) + _trial_problems(trials)
    if problems:
        return problems
    with files.staging_dir() as directory:
        return _check(directory, _uploads(ref1, ref2, trials), options).problems


def _uploads(ref1: File, ref2: File, trials: Sequence[TrialUpload]) -> dict[str, File]:
    uploads: dict[str, File] = {"ref1": ref1, "ref2": ref2}
    for i, t in enumerate(trials):
        uploads[f"trials.{i}"] = t.file
    return uploads


# --- Sessions ---------------------------------------------------------------------------------


def submit_session(
    *,
    user,
    lab: Lab,
    subject: Subject | SubjectSpec,
    date: dt.date,
    ref1: File,
    ref2: File,
    trials: Sequence[TrialUpload],
    options: ProcessOptions = DEFAULT_OPTIONS,
    protocol: str = "",
    notes: str = "",
) -> Session:
    """Check, store and queue a whole session; see the module docstring.

    Returns the new session; its queued run is ``session.runs.get()``. Raises
    UploadRejected (nothing stored, nothing queued), Http404 when ``lab`` or ``subject``
    is not the user's, PermissionDenied when the user's role does not allow uploads.
    """
    policy.require(user, Action.CONTRIBUTE, lab)
    problems = options_problems(options) + _trial_problems(trials)
    if isinstance(subject, SubjectSpec):
        problems += subject_problems(subject)
        if Subject.objects.filter(lab=lab, code=subject.code.strip()).exists():
            problems.append(_code_taken(subject.code))
    else:
        policy.require(user, Action.CONTRIBUTE, subject)
        if subject.lab_id != lab.pk:
            problems.append(UploadProblem("subject", "", "This subject belongs to another lab."))
    if problems:
        raise UploadRejected(problems)

    with files.staging_dir() as directory:
        checked = _check(directory, _uploads(ref1, ref2, trials), options)
        if checked.problems:
            raise UploadRejected(checked.problems)
        saved: list[str] = []
        try:
            with transaction.atomic():
                if isinstance(subject, SubjectSpec):
                    try:
                        with transaction.atomic():
                            subject = _create_subject(user, lab, subject)
                    except IntegrityError:
                        raise UploadRejected([_code_taken(subject.code)]) from None
                stored = {
                    key: _store_upload(checked, key, lab=lab, user=user, saved=saved)
                    for key in checked.staged
                }
                session = Session.objects.create(
                    subject=subject,
                    date=date,
                    protocol=protocol.strip(),
                    notes=notes,
                    side=options.side,
                    cmc34=options.cmc34,
                    max_gap=options.max_gap,
                    lowpass_hz=options.lowpass_hz,
                    profile=options.profile or "",
                    ref1=stored["ref1"],
                    ref2=stored["ref2"],
                    created_by=user,
                )
                # The files were stored before their session existed.
                StoredFile.objects.filter(pk__in=[f.pk for f in stored.values()]).update(
                    session=session
                )
                for i, t in enumerate(trials):
                    Trial.objects.create(
                        session=session,
                        position=i,
                        file=stored[f"trials.{i}"],
                        label=(t.label.strip() or Path(stored[f"trials.{i}"].original_name).stem),
                        grasp_type=t.grasp_type,
                        object_name=t.object_name.strip(),
                        repetition=t.repetition,
                        event_frame=t.event_frame,
                    )
                processing.queue_run(session=session, options=options, user=user)
        except BaseException:
            files.delete_quietly(saved)
            raise
    return session


def _store_upload(
    checked: _Checked, key: str, *, lab: Lab, user, saved: list[str], session=None
) -> StoredFile:
    staged = checked.staged[key]
    stored = files.store_path(
        staged.path,
        lab=lab,
        session=session,
        kind=FileKind.UPLOAD,
        name=staged.name,
        folder="uploads",
        own_folder=True,
        created_by=user,
        parse_summary=parse_summary(checked.captures[key]),
        sha256=staged.sha256,
    )
    saved.append(stored.file.name)
    return stored


def replace_file(
    *,
    user,
    session: Session,
    target: str | Trial,
    upload: File,
    reprocess: bool = True,
):
    """Replace Ref1 (``target="ref1"``), Ref2 (``"ref2"``) or a trial's task file.

    The new file is checked together with the session's other files; on a problem nothing
    changes (UploadRejected). Earlier runs keep their results and their record of the files
    they used. With ``reprocess`` a new run is queued and returned.
    """
    policy.require(user, Action.CONTRIBUTE, session)
    if isinstance(target, Trial):
        if target.session_id != session.pk:
            raise ValueError("The trial belongs to another session.")
        key = f"trials.{target.position}"
    elif target in ("ref1", "ref2"):
        key = target
    else:
        raise ValueError(f"target must be 'ref1', 'ref2' or a Trial; got {target!r}")
    if processing.active_run(session) is not None:
        raise RunInProgress("The session is being processed; replace the file when it is done.")

    options = session.process_options()
    with files.staging_dir() as directory:
        current: dict[str, StoredFile] = {"ref1": session.ref1, "ref2": session.ref2}
        for trial in session.trials.select_related("file"):
            current[f"trials.{trial.position}"] = trial.file
        fixed = {
            k: (files.fetch(f, directory, prefix=k.replace(".", "-")), f.original_name)
            for k, f in current.items()
            if k != key
        }
        checked = _check(directory, {key: upload}, options, fixed=fixed)
        if checked.problems:
            raise UploadRejected(checked.problems)
        saved: list[str] = []
        try:
            with transaction.atomic():
                stored = _store_upload(
                    checked, key, lab=session.lab, user=user, saved=saved, session=session
                )
                if isinstance(target, Trial):
                    target.file = stored
                    target.save(update_fields=["file"])
                else:
                    setattr(session, target, stored)
                    session.save(update_fields=[target])
                run = (
                    processing.queue_run(session=session, options=options, user=user)
                    if (reprocess)
                    else None
                )
        except BaseException:
            files.delete_quietly(saved)
            raise
    return run


def set_event_frame(*, user, trial: Trial, frame: int | None) -> Trial:
    """Choose the frame (as numbered in the file) whose angle values the summaries keep.

    The summaries of every existing result of the trial are updated at once.
    """
    policy.require(user, Action.CONTRIBUTE, trial)
    with transaction.atomic():
        trial.event_frame = frame
        trial.save(update_fields=["event_frame"])
        processing.update_event_values(trial)
    return trial


def update_session(*, user, session: Session, **changes) -> Session:
    """Change the ``date``, ``protocol`` or ``notes`` of ``session``.

    The processing options change with a re-run (``processing.services.reprocess_session``),
    the visibility through ``sharing.services.set_visibility``.
    """
    policy.require(user, Action.CONTRIBUTE, session)
    unknown = set(changes) - {"date", "protocol", "notes"}
    if unknown:
        raise TypeError(f"Unknown session fields: {', '.join(sorted(unknown))}")
    if "protocol" in changes:
        changes["protocol"] = (changes["protocol"] or "").strip()
        if len(changes["protocol"]) > 200:
            raise UploadRejected(
                [UploadProblem("", "", "The protocol is longer than 200 characters.")]
            )
    if "notes" in changes:
        changes["notes"] = changes["notes"] or ""
    if "date" in changes and not isinstance(changes["date"], dt.date):
        raise UploadRejected([UploadProblem("", "", "Give the session date as YYYY-MM-DD.")])
    for name, value in changes.items():
        setattr(session, name, value)
    if changes:
        with transaction.atomic():
            session.save(update_fields=list(changes))
    return session


_TRIAL_LABELS = ("label", "grasp_type", "object_name", "repetition", "event_frame")


def update_trial(*, user, trial: Trial, **changes) -> Trial:
    """Change a trial's labels (``label``, ``grasp_type``, ``object_name``, ``repetition``)
    or its ``event_frame`` (whose summaries are then updated, as by :func:`set_event_frame`)."""
    policy.require(user, Action.CONTRIBUTE, trial)
    unknown = set(changes) - set(_TRIAL_LABELS)
    if unknown:
        raise TypeError(f"Unknown trial fields: {', '.join(sorted(unknown))}")
    merged = {name: getattr(trial, name) for name in _TRIAL_LABELS} | changes
    merged["label"] = (merged["label"] or "").strip()
    merged["object_name"] = (merged["object_name"] or "").strip()
    key = f"trials.{trial.position}"
    problems = [
        UploadProblem(key, p.file_name, p.message)
        for p in _trial_problems(
            [
                TrialUpload(
                    file=File(None, name=trial.file.original_name),
                    label=merged["label"],
                    grasp_type=merged["grasp_type"],
                    object_name=merged["object_name"],
                    repetition=merged["repetition"],
                )
            ]
        )
    ]
    if not merged["label"]:
        problems.append(UploadProblem(key, "", "Give the task a label."))
    if len(merged["object_name"]) > 200:
        problems.append(UploadProblem(key, "", "The object name is longer than 200 characters."))
    if problems:
        raise UploadRejected(problems)
    event_changed = merged["event_frame"] != trial.event_frame
    with transaction.atomic():
        for name in _TRIAL_LABELS:
            setattr(trial, name, merged[name])
        trial.save(update_fields=list(_TRIAL_LABELS))
        if event_changed:
            processing.update_event_values(trial)
    return trial


def add_trial(
    *, user, session: Session, upload: TrialUpload, reprocess: bool = True
) -> tuple[Trial, object]:
    """Add a task file to ``session``, checked with the session's other files.

    Returns ``(trial, run)``: with ``reprocess`` the run queued for the session, else None.
    Raises UploadRejected (nothing changes) or RunInProgress while the session is processed.
    """
    policy.require(user, Action.CONTRIBUTE, session)
    if processing.active_run(session) is not None:
        raise RunInProgress("The session is being processed; add the task when it is done.")
    current: dict[str, StoredFile] = {"ref1": session.ref1, "ref2": session.ref2}
    for trial in session.trials.select_related("file"):
        current[f"trials.{trial.position}"] = trial.file
    position = 1 + max((_trial_index(k) for k in current if k.startswith("trials.")), default=-1)
    key = f"trials.{position}"
    problems = [UploadProblem(key, p.file_name, p.message) for p in _trial_problems([upload])]
    if problems:
        raise UploadRejected(problems)
    options = session.process_options()
    with files.staging_dir() as directory:
        fixed = {
            k: (files.fetch(f, directory, prefix=k.replace(".", "-")), f.original_name)
            for k, f in current.items()
        }
        checked = _check(directory, {key: upload.file}, options, fixed=fixed)
        if checked.problems:
            raise UploadRejected(checked.problems)
        saved: list[str] = []
        try:
            with transaction.atomic():
                # Two additions at once would both take the next position: the second waits.
                Session.objects.select_for_update().filter(pk=session.pk).first()
                if session.trials.filter(position=position).exists():
                    raise RunInProgress("Another task was just added; try again.")
                stored = _store_upload(
                    checked, key, lab=session.lab, user=user, saved=saved, session=session
                )
                trial = Trial.objects.create(
                    session=session,
                    position=position,
                    file=stored,
                    label=upload.label.strip() or Path(stored.original_name).stem,
                    grasp_type=upload.grasp_type,
                    object_name=upload.object_name.strip(),
                    repetition=upload.repetition,
                    event_frame=upload.event_frame,
                )
                run = (
                    processing.queue_run(session=session, options=options, user=user)
                    if reprocess
                    else None
                )
        except BaseException:
            files.delete_quietly(saved)
            raise
    return trial, run
