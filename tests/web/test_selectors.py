"""Reads: every selector shows a user their own labs' data and nothing else (PostgreSQL)."""

from __future__ import annotations

import uuid

import pytest
from django.core.exceptions import PermissionDenied
from django.http import Http404

from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.labs import selectors as labs
from ujiweb.labs import services as lab_services
from ujiweb.labs.models import Consortium, Role
from ujiweb.processing import selectors as processing
from ujiweb.processing.models import AngleSummary, RunStatus
from ujiweb.processing.tasks import process_run
from ujiweb.studies import selectors as studies

pytestmark = pytest.mark.django_db


@pytest.fixture
def two_labs(user, lab, stranger, submit, sent):
    """One session in the user's lab and one in the stranger's lab."""
    mine = submit(user, lab, code="MINE")
    theirs_lab = labs.labs_allowing(stranger).get()
    theirs = submit(stranger, theirs_lab, code="THEIRS")
    return mine, theirs


def test_lists_hold_only_the_users_labs(user, stranger, two_labs):
    mine, theirs = two_labs
    assert [s.code for s in studies.readable_subjects(user)] == ["MINE"]
    assert [s.code for s in studies.readable_subjects(stranger)] == ["THEIRS"]
    assert list(studies.readable_sessions(user)) == [mine]
    assert [lab.name for lab in labs.labs_allowing(user)] == ["Hand Lab"]


def test_another_labs_objects_are_missing_not_forbidden(user, two_labs):
    _, theirs = two_labs
    lookups = [
        (studies.session_by_id, theirs.public_id),
        (studies.subject_by_id, theirs.subject.public_id),
        (studies.trial_by_id, theirs.trials.get().public_id),
        (studies.file_by_id, theirs.ref1.public_id),
        (processing.run_by_id, theirs.runs.get().public_id),
        (labs.lab_by_id, theirs.subject.lab.public_id),
    ]
    for selector, public_id in lookups:
        with pytest.raises(Http404):
            selector(user, public_id)


def test_an_unknown_or_malformed_id_is_missing(user, two_labs):
    with pytest.raises(Http404):
        studies.session_by_id(user, uuid.uuid4())
    with pytest.raises(Http404):
        studies.session_by_id(user, "not-a-uuid")


def test_an_anonymous_user_sees_nothing(two_labs):
    from django.contrib.auth.models import AnonymousUser

    anonymous = AnonymousUser()
    mine, _ = two_labs
    assert not studies.readable_sessions(anonymous).exists()
    with pytest.raises(Http404):
        studies.session_by_id(anonymous, mine.public_id)


def test_a_viewer_sees_the_lab_but_may_not_contribute(make_user, lab, two_labs):
    mine, _ = two_labs
    viewer = make_user("victor")
    lab_services.add_member(lab=lab, user=viewer, role=Role.VIEWER)

    assert studies.session_by_id(viewer, mine.public_id) == mine
    with pytest.raises(PermissionDenied):
        studies.session_by_id(viewer, mine.public_id, Action.CONTRIBUTE)
    assert labs.role_in(viewer, lab) == Role.VIEWER
    assert not policy.allows(viewer, Action.MANAGE, lab)


def test_leaving_a_lab_hides_its_data_at_once(user, lab, make_user, two_labs):
    mine, _ = two_labs
    boss = make_user("boss")
    lab_services.add_member(lab=lab, user=boss, role=Role.MANAGER)
    lab_services.remove_member(lab=lab, user=user, by=boss)
    with pytest.raises(Http404):
        studies.session_by_id(user, mine.public_id)


def test_run_progress_reports_status_and_error_for_the_progress_bar(user, two_labs):
    mine, _ = two_labs
    run = mine.runs.get()
    progress = processing.run_progress(user, run.public_id)
    assert progress.as_dict() == {
        "id": str(run.public_id),
        "status": "queued",
        "progress": 0.0,
        "stage": "Waiting for a worker",
        "error": "",
        "attempts": 0,
        "finished": False,
    }


def test_sessions_carry_their_newest_run(user, two_labs):
    mine, _ = two_labs
    (row,) = processing.attach_latest_runs(list(studies.readable_sessions(user)))
    assert row.latest_run["status"] == RunStatus.QUEUED
    assert row.latest_run["id"] == mine.runs.get().public_id


@pytest.fixture
def processed(user, lab, stranger, submit, sent):
    mine = submit(user, lab, code="MINE")
    process_run.apply(args=[mine.runs.get().pk])
    theirs_lab = labs.labs_allowing(stranger).get()
    theirs = submit(stranger, theirs_lab, code="THEIRS")
    process_run.apply(args=[theirs.runs.get().pk])
    return mine, theirs


def test_results_summaries_and_angle_values_are_scoped_too(user, processed):
    mine, theirs = processed
    their_result = theirs.runs.get().trial_results.get()
    for selector in (processing.summaries_of, processing.angle_data, processing.angle_columns):
        with pytest.raises(Http404):
            selector(user, their_result)
    with pytest.raises(Http404):
        processing.result_by_id(user, their_result.public_id)
    readable = policy.scope(user, Action.VIEW, AngleSummary.objects.all())
    assert {s.trial_result.run.session for s in readable} == {mine}


def test_the_run_report_is_the_librarys_qc_report(user, processed):
    mine, _ = processed
    report = processing.run_report(user, processing.newest_succeeded_run_of_session(user, mine))
    assert report["input_checksums"] == mine.runs.get().input_checksums
    assert report["parameters"]["cmc34"] == "auto"


def test_every_model_holding_lab_data_is_scoped_by_the_policy(user, two_labs):
    """A model added without LAB_LOOKUP would be readable across labs; the policy refuses it."""
    from django.apps import apps

    for label in ("labs", "studies", "processing"):
        for model in apps.get_app_config(label).get_models():
            if model is Consortium:
                continue  # a group of labs, no one lab's data (it was the sharing app's)
            scoped = policy.scope(user, Action.VIEW, model.objects.all())
            assert scoped.count() <= model.objects.count(), model.__name__
