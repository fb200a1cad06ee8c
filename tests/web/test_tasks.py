"""The processing task, run in this process: results, failures, retries and redeliveries."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
from celery.exceptions import SoftTimeLimitExceeded
from django.db import OperationalError
from django.utils import timezone

from kinematics import pipeline
from kinematics.pipeline import ProcessOptions
from ujiweb.processing import formats, limits, runner, services, tasks, worker
from ujiweb.processing.formats import round_values
from ujiweb.processing.models import AngleSummary, ProcessingRun, RunStatus, TrialResult
from ujiweb.processing.tasks import process_run
from ujiweb.studies import files
from ujiweb.studies import services as studies

pytestmark = pytest.mark.django_db(transaction=True)


def library_result(sim_files, options: ProcessOptions | None = None):
    """What the kinematics library computes for the simulated files, called directly."""
    ref1, ref2, task = (
        pipeline.read(p, name=p.name) for p in (sim_files.ref1, sim_files.ref2, sim_files.task)
    )
    return pipeline.process_session(ref1, ref2, [task], options or ProcessOptions())


def stored_table(result: TrialResult) -> formats.AngleData:
    with result.angles.file.open("rb") as f:
        return formats.read_angle_table(f.read())


@pytest.fixture
def queued(user, lab, submit, sent):
    return submit(user, lab).runs.get()


def test_a_run_stores_exactly_the_angles_the_library_computes(queued, sim_files):
    assert process_run.apply(args=[queued.pk]).get() == "succeeded"

    result = TrialResult.objects.get(run=queued)
    expected = library_result(sim_files).tasks[0]
    table = stored_table(result)
    assert table.names == expected.angles.names
    np.testing.assert_array_equal(table.frames, expected.angles.frames)
    np.testing.assert_array_equal(table.values, round_values(expected.angles.values))
    np.testing.assert_array_equal(table.filled, expected.angles.filled)
    assert (result.n_frames, result.rate_hz, result.first_frame) == (
        expected.angles.values.shape[0],
        expected.capture.rate_hz,
        expected.capture.first_frame,
    )


def test_a_run_keeps_the_librarys_output_files_byte_for_byte(queued, sim_files, tmp_path):
    process_run.apply(args=[queued.pk])
    written = {p.name: p for p in pipeline.write_outputs(library_result(sim_files), tmp_path)}

    result = TrialResult.objects.get(run=queued)
    for stored in (result.mot, result.trc, result.angles_csv):
        with stored.file.open("rb") as f:
            assert f.read() == written[stored.original_name].read_bytes(), stored.original_name


def test_a_run_records_timings_attempts_worker_and_the_report(queued):
    process_run.apply(args=[queued.pk])

    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.SUCCEEDED and run.progress == 1.0 and run.error == ""
    assert run.attempts == 1 and run.worker
    assert set(run.timings) >= {"queued_s", "read_s", "compute_s", "write_s", "store_s", "total_s"}
    assert run.started_at <= run.finished_at
    with run.report.file.open("rb") as f:
        assert b'"input_checksums"' in f.read()


def test_summaries_agree_with_the_stored_angle_table(queued):
    process_run.apply(args=[queued.pk])
    result = TrialResult.objects.get(run=queued)
    table = stored_table(result)

    rows = {s.angle: s for s in AngleSummary.objects.filter(trial_result=result)}
    assert set(rows) == set(table.names)
    v = table.column("mcp2_flexion").astype(float)
    row = rows["mcp2_flexion"]
    assert row.group == "index"
    assert row.minimum == pytest.approx(np.nanmin(v))
    assert row.maximum == pytest.approx(np.nanmax(v))
    assert row.mean == pytest.approx(np.nanmean(v), rel=1e-6)
    assert row.range_of_motion == pytest.approx(np.nanmax(v) - np.nanmin(v))
    assert row.n_valid == np.count_nonzero(~np.isnan(v))
    assert row.value_at_event is None  # no event frame chosen


def test_choosing_an_event_frame_fills_the_value_at_that_frame(queued, user):
    process_run.apply(args=[queued.pk])
    result = TrialResult.objects.get(run=queued)
    table = stored_table(result)
    frame = int(table.frames[150])

    studies.set_event_frame(user=user, trial=result.trial, frame=frame)

    row = AngleSummary.objects.get(trial_result=result, angle="pip3_flexion")
    assert row.event_frame == frame
    assert row.value_at_event == pytest.approx(float(table.column("pip3_flexion")[150]))


def test_bad_input_fails_the_run_with_the_librarys_message_and_no_retry(queued, user):
    worker.record_failure(worker.claim_run(queued.pk, worker="t:1"), message="x")
    run = services.queue_run(
        session=queued.session, options=ProcessOptions(profile="no-such-marker-set"), user=user
    )

    assert process_run.apply(args=[run.pk]).get() == "failed"

    run.refresh_from_db()
    assert run.status == RunStatus.FAILED and run.attempts == 1
    assert "no-such-marker-set" in run.error
    assert not run.trial_results.exists()


def test_a_stored_input_that_changed_fails_the_run_and_says_so(queued):
    ref1 = queued.session.ref1
    with open(ref1.file.path, "ab") as f:
        f.write(b"\n")

    process_run.apply(args=[queued.pk])

    queued.refresh_from_db()
    assert queued.status == RunStatus.FAILED
    assert "ref1.csv" in queued.error and "SHA-256" in queued.error


def test_a_redelivered_message_of_a_finished_run_changes_nothing(queued):
    process_run.apply(args=[queued.pk])
    before = list(TrialResult.objects.values_list("pk", "angles__sha256"))

    assert process_run.apply(args=[queued.pk]).get() == "done"

    assert list(TrialResult.objects.values_list("pk", "angles__sha256")) == before
    assert ProcessingRun.objects.get(pk=queued.pk).attempts == 1


def test_a_run_whose_worker_died_is_computed_again_cleanly(queued, settings):
    dead = worker.claim_run(queued.pk, worker="dead-host:4242")
    assert worker.record_progress(dead, 0.4, "Computing")
    ProcessingRun.objects.filter(pk=queued.pk).update(
        heartbeat_at=timezone.now() - dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS + 1)
    )

    assert process_run.apply(args=[queued.pk]).get() == "succeeded"

    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.SUCCEEDED and run.attempts == 2
    assert run.trial_results.count() == 1
    assert "/a2/" in run.trial_results.get().angles.file.name


def test_the_files_of_a_dead_attempt_are_removed_once_a_later_one_succeeds(
    queued, settings, media_root
):
    dead = worker.claim_run(queued.pk, worker="dead-host:4242")
    lab = queued.session.subject.lab
    folder = media_root / f"labs/{lab.public_id}/runs/{queued.public_id}/a{dead.attempt}/x"
    folder.mkdir(parents=True)
    (folder / "grasp.mot").write_text("half-written")
    ProcessingRun.objects.filter(pk=queued.pk).update(
        heartbeat_at=timezone.now() - dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS + 1)
    )

    process_run.apply(args=[queued.pk])

    assert not (folder / "grasp.mot").exists()
    result = TrialResult.objects.get(run=queued)
    assert result.mot.file.storage.exists(result.mot.file.name)


def test_a_run_whose_workers_keep_dying_is_given_up_as_failed(queued, settings):
    settings.UJIWEB_RUN_MAX_ATTEMPTS = 2
    stale = timezone.now() - dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS + 1)
    for _ in range(2):
        assert isinstance(worker.claim_run(queued.pk, worker="oom:1"), worker.Claim)
        ProcessingRun.objects.filter(pk=queued.pk).update(heartbeat_at=stale)

    assert process_run.apply(args=[queued.pk]).get() == "abandoned"

    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.FAILED and run.error == worker.abandoned_message(2)
    assert run.attempts == 2


def test_a_delivery_waits_while_another_worker_holds_a_live_lease(queued, settings):
    settings.UJIWEB_RUN_MAX_WAITS = 2
    live = worker.claim_run(queued.pk, worker="busy-host:1")

    # Eagerly applied, each wait is retried at once; a worker would wait for the lease.
    assert process_run.apply(args=[queued.pk]).get() == "busy"

    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.RUNNING and run.claim_token == live.token
    assert run.attempts == 1


def test_a_storage_outage_is_retried_a_bounded_number_of_times_then_fails(
    queued, settings, monkeypatch
):
    settings.UJIWEB_RUN_MAX_RETRIES = 2
    settings.UJIWEB_RUN_RETRY_DELAY_SECONDS = 0
    calls = []

    def unreachable(*args, **kwargs):
        calls.append(1)
        raise ConnectionError("storage endpoint unreachable")

    monkeypatch.setattr(files, "fetch", unreachable)

    outcome = process_run.apply(args=[queued.pk])

    assert isinstance(outcome.result, ConnectionError)
    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.FAILED
    assert run.error == tasks.unreachable_message(3, ConnectionError())
    assert run.attempts == 3 and len(calls) == 3


def test_a_storage_outage_that_ends_lets_the_retry_succeed(queued, settings, monkeypatch):
    settings.UJIWEB_RUN_RETRY_DELAY_SECONDS = 0
    real_fetch = files.fetch
    calls = []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise ConnectionError("storage endpoint unreachable")
        return real_fetch(*args, **kwargs)

    monkeypatch.setattr(files, "fetch", flaky)

    process_run.apply(args=[queued.pk])

    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.SUCCEEDED and run.attempts == 2


def test_an_unexpected_error_fails_the_run_without_showing_the_traceback(queued, monkeypatch):
    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(formats, "angle_table_bytes", broken)

    outcome = process_run.apply(args=[queued.pk])

    assert isinstance(outcome.result, ZeroDivisionError)
    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.FAILED and run.error == tasks.INTERNAL_ERROR
    assert "ZeroDivisionError" in run.error_detail and run.attempts == 1


# --- Outages and lost workers are told apart (no message lost, honest messages) -------------


def test_a_message_that_arrives_while_the_database_is_unreachable_is_retried_not_lost(
    queued, settings, monkeypatch
):
    settings.UJIWEB_RUN_RETRY_DELAY_SECONDS = 0
    real_claim = worker.claim_run
    calls = []

    def database_down_once(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise OperationalError("connection to server at 127.0.0.1 failed")
        return real_claim(*args, **kwargs)

    monkeypatch.setattr(worker, "claim_run", database_down_once)

    assert process_run.apply(args=[queued.pk]).get() == "succeeded"
    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.SUCCEEDED and len(calls) == 2


def test_errors_that_leave_the_run_unreleased_resume_it_without_counting_a_lost_worker(
    queued, settings, monkeypatch
):
    # Dropped database connections: the run fails mid-way and, the database being down at
    # that moment too, cannot even be given back to the queue; its lease stays live.
    settings.UJIWEB_RUN_RETRY_DELAY_SECONDS = 0
    settings.UJIWEB_RUN_MAX_RETRIES = 3
    real_execute = runner.execute
    calls = []

    def dropped_connection(claim):
        calls.append(1)
        if len(calls) <= 3:
            raise OperationalError("server closed the connection unexpectedly")
        return real_execute(claim)

    def unreachable(*args, **kwargs):
        raise OperationalError("connection refused")

    monkeypatch.setattr(runner, "execute", dropped_connection)
    monkeypatch.setattr(worker, "release_for_retry", unreachable)

    assert process_run.apply(args=[queued.pk]).get() == "succeeded"
    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.SUCCEEDED
    assert (run.attempts, run.lost_workers) == (4, 0)


def test_an_outage_that_outlasts_the_retries_says_so_and_blames_no_worker(
    queued, settings, monkeypatch
):
    settings.UJIWEB_RUN_RETRY_DELAY_SECONDS = 0
    settings.UJIWEB_RUN_MAX_RETRIES = 2

    def dropped_connection(*args, **kwargs):
        raise OperationalError("server closed the connection unexpectedly")

    monkeypatch.setattr(runner, "execute", dropped_connection)
    monkeypatch.setattr(worker, "release_for_retry", dropped_connection)

    process_run.apply(args=[queued.pk])

    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.FAILED and run.lost_workers == 0
    assert run.error == tasks.unreachable_message(3, OperationalError())
    assert "3 times in a row (OperationalError)" in run.error and "lost" not in run.error


# --- A failed run keeps no file ---------------------------------------------------------------


def run_files(media_root, run) -> list[str]:
    folder = media_root / f"labs/{run.session.subject.lab.public_id}/runs/{run.public_id}"
    return sorted(str(p) for p in folder.rglob("*") if p.is_file())


def test_a_run_that_fails_after_storing_results_leaves_no_file_behind(
    queued, media_root, monkeypatch
):
    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug while recording")

    monkeypatch.setattr(worker, "record_success", broken)

    process_run.apply(args=[queued.pk])

    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.FAILED
    assert run_files(media_root, run) == []


def test_a_run_given_up_after_its_workers_died_removes_what_they_stored(
    queued, settings, media_root
):
    settings.UJIWEB_RUN_MAX_ATTEMPTS = 1
    dead = worker.claim_run(queued.pk, worker="oom:1")
    lab = queued.session.subject.lab
    folder = media_root / f"labs/{lab.public_id}/runs/{queued.public_id}/a{dead.attempt}/x"
    folder.mkdir(parents=True)
    (folder / "grasp.mot").write_text("half-written")
    ProcessingRun.objects.filter(pk=queued.pk).update(
        heartbeat_at=timezone.now() - dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS + 1)
    )

    assert process_run.apply(args=[queued.pk]).get() == "abandoned"
    assert run_files(media_root, queued) == []


# --- Time limits ------------------------------------------------------------------------------


def test_a_run_past_its_soft_time_limit_fails_with_a_message_that_says_so(queued, monkeypatch):
    def stuck(*args, **kwargs):
        raise SoftTimeLimitExceeded()  # what the pool raises in the task at the soft limit

    monkeypatch.setattr(pipeline, "process_session", stuck)

    assert process_run.apply(args=[queued.pk]).get() == "failed"

    run = ProcessingRun.objects.get(pk=queued.pk)
    assert run.status == RunStatus.FAILED
    assert run.error == limits.message(limits.limits_of(run))
    assert "time limit" in run.error and "MB" in run.error
