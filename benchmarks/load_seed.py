"""A realistic database for the load benchmark (``bench_load.py``): several labs and users,
sessions with processed trials, sessions shared between labs and runs in progress.

One simulated session per lab is uploaded and processed through the application's own
services (the worker's code, run in this process); the rest of each lab's sessions are rows
that reuse its stored files and copy its results and summaries, as a database that has
processed them would hold. Every user gets a personal API token and a signed-in browser
session (the key of a ``django.contrib.sessions`` row), so the load run needs no login.
"""

from __future__ import annotations

import datetime as dt
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

#: Tasks of every session: (label, Feix grasp type, object); each is done ``REPETITIONS`` times.
TASKS = (("Cylinder grasp", 2, "Cylinder 30 mm"), ("Pinch", 9, "Coin"), ("Key grip", 16, "Key"))
REPETITIONS = 2
ROLES = ("manager", "contributor", "contributor", "viewer", "viewer")


@dataclass
class SeedUser:
    """What a simulated browser or script of one user needs (JSON-ready)."""

    username: str
    token: str
    cookie: str  # the sessionid cookie of a signed-in browser
    labs: list[str] = field(default_factory=list)
    sessions: list[str] = field(default_factory=list)  # readable sessions with results
    active_sessions: list[str] = field(default_factory=list)  # with a run in progress
    trials: list[str] = field(default_factory=list)  # trials with results
    results: list[str] = field(default_factory=list)  # the newest result of each trial
    subjects: list[str] = field(default_factory=list)


def _process_template(lab, user, work: Path, seed: int, trial_seconds: float):
    """Upload and process one simulated session of ``lab``; returns it (a run succeeded)."""
    from django.core.files.uploadedfile import SimpleUploadedFile

    from kinematics.simulate import simulate_session, write_session
    from ujiweb.studies import services as studies

    paths = write_session(
        simulate_session(seed=seed, duration_s=trial_seconds, noise_mm=0.2), work / f"sim{seed}"
    )

    def up(p: Path) -> SimpleUploadedFile:
        return SimpleUploadedFile(p.name, p.read_bytes(), "text/csv")

    # The same capture for every task keeps the upload small; the upload refuses a task file
    # sent twice, so each task after the first is added as rows below.
    session = studies.submit_session(
        user=user,
        lab=lab,
        subject=studies.SubjectSpec(code="S000"),
        date=dt.date(2026, 1, 5),
        protocol="Grasps",
        ref1=up(paths["ref1"]),
        ref2=up(paths["ref2"]),
        trials=[studies.TrialUpload(file=up(paths["task"]), label=TASKS[0][0], grasp_type=2)],
    )
    run = session.runs.get()
    if run.status != "succeeded":
        raise SystemExit(f"the template session of {lab.name} did not succeed: {run.error}")
    return session


def _copy_session(template, subject, day: int, visibility: str, copies: list, specs=None):
    """Rows of one more processed session of ``subject`` shaped like ``template``: every task
    of ``TASKS`` ``REPETITIONS`` times (or the ``(label, grasp, object, repetition)`` of
    ``specs``), a succeeded run with the template's report and model whose inputs are the
    template's files, each trial's result with the template's files and summaries."""
    from ujiweb.processing.models import AngleSummary, ProcessingRun, RunStatus, TrialResult
    from ujiweb.studies.models import Session, Trial

    run0 = template.runs.get()
    result0 = run0.trial_results.get()
    summaries0 = list(result0.summaries.order_by("id"))
    session = Session.objects.create(
        subject=subject,
        date=dt.date(2026, 1, 5) + dt.timedelta(days=day),
        protocol=template.protocol,
        ref1=template.ref1,
        ref2=template.ref2,
        visibility=visibility,
    )
    task_file = template.trials.get().file
    if specs is None:
        specs = [(label, grasp, obj, rep) for label, grasp, obj in TASKS
                 for rep in range(1, REPETITIONS + 1)]  # fmt: skip
    trials = Trial.objects.bulk_create(
        [
            Trial(
                session=session,
                position=i,
                file=task_file,
                label=label,
                grasp_type=grasp,
                object_name=obj,
                repetition=rep,
            )
            for i, (label, grasp, obj, rep) in enumerate(specs)
        ]
    )
    # the run read the template's files, one task input per trial (as queue_run records them)
    inputs = run0.inputs[:2] + [{**run0.inputs[2], "trial": str(t.public_id)} for t in trials]
    run = ProcessingRun.objects.create(
        session=session,
        status=RunStatus.SUCCEEDED,
        progress=1.0,
        stage="Done",
        parameters=run0.parameters,
        code_version=run0.code_version,
        inputs=inputs,
        input_checksums=run0.input_checksums,
        timings=run0.timings,
        attempts=1,
        started_at=run0.started_at,
        finished_at=run0.finished_at,
        report=run0.report,
        model_file=run0.model_file,
        verdict=run0.verdict,
        verdict_reasons=run0.verdict_reasons,
    )
    results = TrialResult.objects.bulk_create(
        [
            TrialResult(
                run=run,
                trial=t,
                name=f"{t.label} {t.repetition}",
                n_frames=result0.n_frames,
                rate_hz=result0.rate_hz,
                first_frame=result0.first_frame,
                angles=result0.angles,
                angles_csv=result0.angles_csv,
                mot=result0.mot,
                trc=result0.trc,
                qc=result0.qc,
                verdict=result0.verdict,
            )
            for t in trials
        ]
    )
    copies.extend(
        AngleSummary(
            trial_result=r,
            **{
                f.name: getattr(s, f.name)
                for f in AngleSummary._meta.concrete_fields
                if f.name not in ("id", "trial_result")
            },
        )
        for r in results
        for s in summaries0
    )
    return session


def seed(
    work: Path,
    *,
    n_labs: int = 4,
    subjects_per_lab: int = 12,
    sessions_per_subject: int = 2,
    trial_seconds: float = 30.0,
) -> list[SeedUser]:
    """Fill the (migrated, empty) database; returns every user with what they read."""
    from django.contrib.auth import get_user_model
    from django.contrib.sessions.backends.db import SessionStore
    from django.db import connection, transaction

    from ujiweb.api import services as tokens
    from ujiweb.celery import app
    from ujiweb.labs import services as labs
    from ujiweb.processing.models import AngleSummary, ProcessingRun, RunStatus
    from ujiweb.studies.models import Session, Subject, Trial, Visibility

    app.conf.task_always_eager = True  # the template sessions are computed here
    rng = random.Random(7)
    t0 = time.perf_counter()
    User = get_user_model()
    lab_list, members = [], {}
    for i in range(n_labs):
        lab = labs.create_lab(name=f"Hand Lab {chr(65 + i)}")
        lab_list.append(lab)
        for j, role in enumerate(ROLES):
            user = User.objects.create_user(f"lab{i}-user{j}", password=None)
            labs.add_member(lab=lab, user=user, role=role)
            members.setdefault(lab.pk, []).append(user)
    templates = [
        _process_template(lab, members[lab.pk][0], work, 100 + i, trial_seconds)
        for i, lab in enumerate(lab_list)
    ]
    t_processed = time.perf_counter() - t0
    by_lab: dict[int, list] = {lab.pk: [] for lab in lab_list}
    with transaction.atomic():
        summaries: list = []
        for lab, template in zip(lab_list, templates, strict=True):
            for s in range(subjects_per_lab):
                subject = Subject.objects.create(lab=lab, code=f"S{s + 1:03d}")
                for k in range(sessions_per_subject):
                    # Lab B's sessions are shared with lab A; a few of every lab are public.
                    visibility = (
                        Visibility.PUBLIC
                        if (s + k) % 11 == 0
                        else Visibility.LABS
                        if lab == lab_list[1 % n_labs]
                        else Visibility.PRIVATE
                    )
                    session = _copy_session(template, subject, 7 * s + k, visibility, summaries)
                    if visibility == Visibility.LABS:
                        session.shared_with.add(lab_list[0])
                    by_lab[lab.pk].append(session)
        AngleSummary.objects.bulk_create(summaries, batch_size=5000)
        # One session per lab being processed again: what the progress bar polls.
        active: dict[int, Session] = {}
        for lab in lab_list:
            session = by_lab[lab.pk][0]
            ProcessingRun.objects.create(
                session=session,
                status=RunStatus.RUNNING,
                progress=0.4,
                stage="Computing the angles of task 3 of 6",
                parameters=session.runs.get().parameters,
                attempts=1,
            )
            active[lab.pk] = session
    if connection.vendor == "postgresql":
        with connection.cursor() as cursor:
            cursor.execute("ANALYZE")  # what autovacuum does soon after a bulk load

    users: list[SeedUser] = []
    for lab in lab_list:
        for user in members[lab.pk]:
            store = SessionStore()
            store["_auth_user_id"] = str(user.pk)
            store["_auth_user_backend"] = "django.contrib.auth.backends.ModelBackend"
            store["_auth_user_hash"] = user.get_session_auth_hash()
            store.create()
            _, key = tokens.create_token(user=user, name="load benchmark")
            readable = list(by_lab[lab.pk])
            if lab == lab_list[0] and n_labs > 1:
                readable += [s for s in by_lab[lab_list[1].pk] if s.visibility == Visibility.LABS]
            readable = [s for s in readable if s.pk != active[lab.pk].pk]
            rng.shuffle(readable)
            seed_user = SeedUser(
                username=user.username,
                token=key,
                cookie=store.session_key,
                labs=[str(lab.public_id)],
                sessions=[str(s.public_id) for s in readable],
                active_sessions=[str(active[lab.pk].public_id)],
                subjects=sorted({str(s.subject.public_id) for s in readable}),
            )
            for s in readable[:20]:
                for t in s.trials.order_by("position"):
                    seed_user.trials.append(str(t.public_id))
                    seed_user.results.append(str(t.results.get().public_id))
            users.append(seed_user)
    print(
        f"seeded {n_labs} labs, {len(users)} users, {Session.objects.count()} sessions, "
        f"{Trial.objects.count():,} trials of {trial_seconds:g} s "
        f"({templates[0].trials.get().results.get().n_frames} frames); {n_labs} sessions "
        f"processed in {t_processed:.0f} s, the rest copied in "
        f"{time.perf_counter() - t0 - t_processed:.0f} s"
    )
    return users
