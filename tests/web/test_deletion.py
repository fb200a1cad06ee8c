"""Deleting subjects and sessions: every row and every byte goes, and the audit log says so."""

from __future__ import annotations

import datetime as dt

import pytest
from django.core.exceptions import PermissionDenied
from django.core.files.storage import default_storage
from django.utils import timezone

from ujiweb.audit.models import AuditAction, AuditEvent
from ujiweb.labs import services as labs
from ujiweb.labs.models import Role
from ujiweb.processing.models import AngleSummary, ProcessingRun, RunStatus, TrialResult
from ujiweb.processing.services import RunInProgress
from ujiweb.processing.tasks import process_run
from ujiweb.studies import deletion
from ujiweb.studies.models import Session, StoredFile, Subject, Trial

pytestmark = pytest.mark.django_db


@pytest.fixture
def manager(user, lab):
    labs.add_member(lab=lab, user=user, role=Role.MANAGER)
    return user


@pytest.fixture
def processed(manager, lab, submit, sent):
    session = submit(manager, lab, code="S01")
    process_run.apply(args=[sent[-1]])
    return session


def stored_names(session) -> list[str]:
    return list(StoredFile.objects.filter(session=session).values_list("file", flat=True))


def test_the_plan_counts_what_a_session_deletion_removes(manager, processed):
    plan = deletion.plan_session(manager, processed)
    files = StoredFile.objects.filter(session=processed)
    assert (plan.trials, plan.runs, plan.results) == (1, 1, 1)
    assert plan.files == files.count() >= 8  # ref1, ref2, task, angles, csv, mot, trc, report
    assert plan.bytes == sum(f.size for f in files)
    assert plan.sentence().startswith("1 trial, 1 run with 1 trial result and ")


def test_deleting_a_session_removes_its_rows_and_bytes(
    manager, lab, processed, media_root, django_capture_on_commit_callbacks
):
    names = stored_names(processed)
    assert names and all(default_storage.exists(n) for n in names)
    run_folder = media_root / f"labs/{lab.public_id}/runs/{processed.runs.get().public_id}"
    assert run_folder.is_dir()

    with django_capture_on_commit_callbacks(execute=True):
        plan = deletion.delete_session(user=manager, session=processed)

    assert plan.files == len(names)
    assert not Session.objects.filter(pk=processed.pk).exists()
    assert not Trial.objects.exists()
    assert not ProcessingRun.objects.exists()
    assert not TrialResult.objects.exists() and not AngleSummary.objects.exists()
    assert not StoredFile.objects.exists()
    assert not any(default_storage.exists(n) for n in names)
    assert not run_folder.exists(), "no folder of the deleted run stays behind"
    assert Subject.objects.filter(code="S01").exists(), "the subject stays"
    event = AuditEvent.objects.get(action=AuditAction.SESSION_DELETED)
    assert event.object_id == processed.public_id
    assert event.details["files"] == len(names)


def test_deleting_a_subject_removes_all_its_sessions(
    manager, lab, submit, sim_files, other_sim_files, processed, django_capture_on_commit_callbacks
):
    second = submit(
        manager, lab, subject=processed.subject, date=dt.date(2026, 3, 9), files=other_sim_files
    )
    names = stored_names(processed) + stored_names(second)
    plan = deletion.plan_subject(manager, processed.subject)
    assert (plan.sessions, plan.trials, plan.runs) == (2, 2, 2)
    assert plan.sentence().startswith("2 sessions, 2 trials, 2 runs")

    with django_capture_on_commit_callbacks(execute=True):
        deletion.delete_subject(user=manager, subject=processed.subject)

    assert not Subject.objects.exists() and not Session.objects.exists()
    assert not StoredFile.objects.exists()
    assert not any(default_storage.exists(n) for n in names)
    assert AuditEvent.objects.get(action=AuditAction.SUBJECT_DELETED).object_label == "S01"


def test_a_contributor_may_not_delete(make_user, lab, processed):
    contributor = make_user("carl")
    labs.add_member(lab=lab, user=contributor, role=Role.CONTRIBUTOR)
    with pytest.raises(PermissionDenied):
        deletion.delete_session(user=contributor, session=processed)
    with pytest.raises(PermissionDenied):
        deletion.plan_subject(contributor, processed.subject)
    assert Session.objects.filter(pk=processed.pk).exists()


def test_a_session_a_worker_is_computing_is_not_deleted(manager, processed, submit, lab):
    ProcessingRun.objects.filter(session=processed).update(
        status=RunStatus.RUNNING, heartbeat_at=timezone.now()
    )
    with pytest.raises(RunInProgress):
        deletion.delete_session(user=manager, session=processed)
    # A worker that died long ago holds nothing: the session can go.
    ProcessingRun.objects.filter(session=processed).update(
        heartbeat_at=timezone.now() - dt.timedelta(hours=1)
    )
    deletion.delete_session(user=manager, session=processed)
    assert not Session.objects.filter(pk=processed.pk).exists()


def test_a_queued_run_goes_with_its_session_and_its_message_finds_nothing(
    manager, lab, submit, sent
):
    session = submit(manager, lab, code="Q01")
    run_id = sent[-1]
    deletion.delete_session(user=manager, session=session)
    process_run.apply(args=[run_id])  # the message arrives after the deletion
    assert not ProcessingRun.objects.filter(pk=run_id).exists()
    assert not StoredFile.objects.exists()
