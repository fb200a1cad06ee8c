"""Changing a stored session's files: adding a task file, checked with the session's others."""

from __future__ import annotations

import dataclasses

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from kinematics import simulate
from ujiweb.processing.models import RunStatus
from ujiweb.processing.services import RunInProgress
from ujiweb.processing.tasks import process_run
from ujiweb.studies import services as studies
from ujiweb.studies.models import StoredFile
from ujiweb.studies.services import Refused, TrialUpload

pytestmark = pytest.mark.django_db


def test_a_task_added_to_a_session_is_checked_stored_and_queued(
    user, lab, submit, sent, sim_files, django_capture_on_commit_callbacks
):
    session = submit(user, lab)
    process_run.apply(args=[sent[-1]])
    _, _, task = sim_files.uploads(task_name="second.csv")
    with django_capture_on_commit_callbacks(execute=True):
        trial, run = studies.add_trial(
            user=user, session=session, upload=TrialUpload(file=task, label="Again", repetition=2)
        )
    assert (trial.position, trial.label, trial.repetition) == (1, "Again", 2)
    assert trial.file.session == session
    assert sent[-1] == run.pk
    process_run.apply(args=[run.pk])
    run.refresh_from_db()
    assert run.status == RunStatus.SUCCEEDED, run.error
    assert run.trial_results.count() == 2


def test_a_task_that_does_not_fit_the_session_is_refused_and_nothing_changes(
    user, lab, submit, sent, tmp_path
):
    from kinematics.io.vicon_csv import write_vicon_csv

    session = submit(user, lab)
    process_run.apply(args=[sent[-1]])
    sim = simulate.simulate_session(seed=11, duration_s=3.0)
    task = dataclasses.replace(
        sim.task, markers=tuple(c for c in sim.task.markers if c.name != "FT3")
    )
    write_vicon_csv(tmp_path / "no_ft3.csv", task)
    bad = SimpleUploadedFile("no_ft3.csv", (tmp_path / "no_ft3.csv").read_bytes())
    files_before = StoredFile.objects.count()
    with pytest.raises(Refused) as rejected:
        studies.add_trial(user=user, session=session, upload=TrialUpload(file=bad))
    assert "FT3" in " ".join(rejected.value.for_field("trials.1"))
    assert session.trials.count() == 1
    assert StoredFile.objects.count() == files_before


def test_no_task_is_added_while_the_session_is_being_processed(user, lab, submit, sent, sim_files):
    session = submit(user, lab)  # its run is still queued
    _, _, task = sim_files.uploads()
    with pytest.raises(RunInProgress):
        studies.add_trial(user=user, session=session, upload=TrialUpload(file=task))
