"""Management commands: the demo data and requeuing stale runs."""

from __future__ import annotations

import datetime as dt
import io

import pytest
from django.contrib.auth import authenticate
from django.core.management import CommandError, call_command
from django.utils import timezone

from ujiweb.labs.models import Lab
from ujiweb.processing.models import ProcessingRun, RunStatus
from ujiweb.studies.models import Session

pytestmark = pytest.mark.django_db


def test_demo_creates_a_lab_a_user_and_an_already_processed_session(settings, sent):
    settings.DEBUG = True
    call_command("demo", stdout=io.StringIO())
    call_command("demo", stdout=io.StringIO())  # a second time changes nothing

    user = authenticate(username="demo", password="demo")
    assert user is not None
    lab = Lab.objects.get(name="Demo Lab")
    assert lab.memberships.get(user=user).role == "manager"
    session = Session.objects.get(subject__lab=lab)
    run = session.runs.get()
    assert run.status == RunStatus.SUCCEEDED, run.error
    assert run.trial_results.get().summaries.count() > 30


def test_demo_refuses_to_create_a_known_password_with_debug_off(settings):
    settings.DEBUG = False
    with pytest.raises(CommandError):
        call_command("demo", stdout=io.StringIO())
    assert not Lab.objects.exists()


def test_requeue_runs_sends_the_stale_runs_again(user, lab, submit, sent):
    run = submit(user, lab).runs.get()
    sent.clear()
    out = io.StringIO()

    call_command("requeue_runs", "--minutes", "5", stdout=out)
    assert sent == []  # queued a moment ago: its message is surely on its way

    ProcessingRun.objects.filter(pk=run.pk).update(
        created_at=timezone.now() - dt.timedelta(minutes=6)
    )
    call_command("requeue_runs", "--minutes", "5", stdout=out)
    assert sent == [run.pk]
