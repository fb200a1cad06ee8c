"""Editing a stored session: its date, protocol and notes, a trial's labels and event frame."""

from __future__ import annotations

import datetime as dt

import pytest
from django.core.exceptions import PermissionDenied

from ujiweb.labs import services as labs
from ujiweb.labs.models import Role
from ujiweb.processing.tasks import process_run
from ujiweb.studies import services as studies
from ujiweb.studies.services import Refused

pytestmark = pytest.mark.django_db


def test_a_contributor_changes_the_date_protocol_and_notes(user, lab, submit, sent):
    session = submit(user, lab)
    studies.update_session(
        user=user, session=session, date=dt.date(2026, 4, 1), protocol=" SHAP ", notes="n"
    )
    session.refresh_from_db()
    assert (session.date, session.protocol, session.notes) == (dt.date(2026, 4, 1), "SHAP", "n")


def test_a_viewer_may_not_edit_a_session(make_user, user, lab, submit, sent):
    session = submit(user, lab)
    viewer = make_user("vera")
    labs.add_member(lab=lab, user=viewer, role=Role.VIEWER)
    with pytest.raises(PermissionDenied):
        studies.update_session(user=viewer, session=session, protocol="x")


def test_changing_a_trials_event_frame_updates_its_summaries(user, lab, submit, sent):
    session = submit(user, lab)
    process_run.apply(args=[sent[-1]])
    trial = session.trials.get()
    frame = trial.results.get().first_frame + 10
    studies.update_trial(user=user, trial=trial, label="Pinch", grasp_type=9, event_frame=frame)
    trial.refresh_from_db()
    assert (trial.label, trial.grasp_type, trial.event_frame) == ("Pinch", 9, frame)
    summary = trial.results.get().summaries.get(angle="mcp2_flexion")
    assert summary.event_frame == frame and summary.value_at_event is not None


def test_trial_labels_are_checked_like_the_upload_forms(user, lab, submit, sent):
    trial = submit(user, lab).trials.get()
    with pytest.raises(Refused) as rejected:
        studies.update_trial(user=user, trial=trial, grasp_type=40, repetition=0, label=" ")
    messages = " ".join(rejected.value.for_field("trials.0"))
    assert "not in the Feix taxonomy" in messages
    assert "starts at 1" in messages
    assert "Give the task a label" in messages
