"""The sweep publishes again the runs no worker will otherwise take, once per period."""

from __future__ import annotations

import datetime as dt
import os
import sqlite3
import subprocess
import sys

import pytest
from django.utils import timezone

from ujiweb.processing import services, sweep, worker
from ujiweb.processing.models import ProcessingRun, RunStatus

from .conftest import QUEUE, ROOT, wait_for

pytestmark = pytest.mark.django_db(transaction=True)


@pytest.fixture
def published(monkeypatch) -> list[int]:
    """Run ids the sweep publishes, recorded instead of sent to the broker."""
    ids: list[int] = []
    monkeypatch.setattr(services, "enqueue", lambda run_id, record=True: ids.append(run_id))
    return ids


@pytest.fixture
def lost_upload(user, lab, submit, sent) -> ProcessingRun:
    """A run whose task never reached the broker (it was down when the upload committed)."""
    run = submit(user, lab).runs.get()
    assert run.published_at is None
    return run


def age(run: ProcessingRun, seconds: float, *fields: str) -> None:
    then = timezone.now() - dt.timedelta(seconds=seconds)
    ProcessingRun.objects.filter(pk=run.pk).update(**{f: then for f in fields})


def test_a_run_whose_publish_failed_is_published_once_a_sweep_interval_has_passed(
    lost_upload, published, settings
):
    assert sweep.sweep_once() == []  # just uploaded: its publish may still be on its way
    age(lost_upload, settings.UJIWEB_RUN_SWEEP_SECONDS + 1, "created_at")

    assert sweep.sweep_once() == [lost_upload.pk]
    assert published == [lost_upload.pk]
    assert ProcessingRun.objects.get(pk=lost_upload.pk).published_at is not None


def test_two_sweeps_publish_a_run_once_per_period(lost_upload, published, settings):
    age(lost_upload, settings.UJIWEB_RUN_SWEEP_SECONDS + 1, "created_at")

    first, second = sweep.sweep_once(), sweep.sweep_once()

    assert (first, second) == ([lost_upload.pk], [])
    assert published == [lost_upload.pk]


def test_a_queued_run_the_broker_holds_is_published_again_only_after_the_requeue_period(
    lost_upload, published, settings
):
    age(lost_upload, 10 * settings.UJIWEB_RUN_SWEEP_SECONDS, "created_at")
    age(lost_upload, settings.UJIWEB_RUN_REQUEUE_SECONDS - 5, "published_at")
    assert sweep.sweep_once() == []

    age(lost_upload, settings.UJIWEB_RUN_REQUEUE_SECONDS + 1, "published_at")
    assert sweep.sweep_once() == [lost_upload.pk]


def test_a_running_run_whose_lease_expired_is_published_again_once_per_lease(
    lost_upload, published, settings
):
    claim = worker.claim_run(lost_upload.pk, worker="killed-host:1")
    assert isinstance(claim, worker.Claim)
    assert sweep.sweep_once() == []  # its worker renews the lease

    age(lost_upload, settings.UJIWEB_RUN_LEASE_SECONDS + 1, "heartbeat_at", "created_at")
    assert sweep.sweep_once() == [lost_upload.pk]
    assert sweep.sweep_once() == []  # not again before another lease has passed


def test_finished_runs_are_never_published_again(lost_upload, published, settings):
    ProcessingRun.objects.filter(pk=lost_upload.pk).update(status=RunStatus.FAILED)
    age(lost_upload, settings.UJIWEB_RUN_REQUEUE_SECONDS + 1, "created_at", "heartbeat_at")

    assert sweep.sweep_once() == []


def test_a_sweep_that_cannot_reach_the_broker_leaves_the_run_for_the_next_pass(
    lost_upload, monkeypatch, settings
):
    age(lost_upload, settings.UJIWEB_RUN_SWEEP_SECONDS + 1, "created_at")

    def broker_down(run_id, record=True):
        raise ConnectionRefusedError("broker down")

    monkeypatch.setattr(services, "enqueue", broker_down)
    assert sweep.sweep_once() == []
    assert ProcessingRun.objects.get(pk=lost_upload.pk).published_at is None


@pytest.mark.integration
def test_a_worker_computes_an_upload_whose_task_never_reached_the_broker(lost_upload, start_worker):
    worker_process = start_worker(UJIWEB_RUN_SWEEP_SECONDS=1)

    run = wait_for(
        lambda: ProcessingRun.objects.filter(
            pk=lost_upload.pk, status__in=[RunStatus.SUCCEEDED, RunStatus.FAILED]
        ).first(),
        timeout=120,
        what="the sweep to publish the run and the worker to compute it",
    )
    assert run.status == RunStatus.SUCCEEDED, (run.error, worker_process.log())
    assert run.attempts == 1


@pytest.mark.integration
def test_a_worker_takes_over_a_run_whose_worker_disappeared_without_waiting_for_the_broker(
    lost_upload, start_worker, settings
):
    # Claimed by a worker that was then killed: its message sits with the dead worker until
    # the broker's visibility timeout (an hour); the run's lease expires in seconds.
    assert isinstance(worker.claim_run(lost_upload.pk, worker="killed-host:1"), worker.Claim)
    age(lost_upload, 10, "heartbeat_at", "created_at")
    worker_process = start_worker(UJIWEB_RUN_SWEEP_SECONDS=1)

    run = wait_for(
        lambda: ProcessingRun.objects.filter(
            pk=lost_upload.pk, status__in=[RunStatus.SUCCEEDED, RunStatus.FAILED]
        ).first(),
        timeout=120,
        what="another worker to take the run over",
    )
    assert run.status == RunStatus.SUCCEEDED, (run.error, worker_process.log())
    assert (run.attempts, run.lost_workers) == (2, 1)


@pytest.mark.integration
def test_the_one_worker_of_the_embedded_sqlite_defaults_republishes_a_run_its_broker_lost(
    tmp_path,
):
    """scripts/run's setup: SQLite database, SQLite broker, one worker; no server at all."""
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "CELERY_BROKER_URL")}
    env |= {"UJIWEB_VAR_DIR": str(tmp_path), "UJIWEB_MEDIA_ROOT": str(tmp_path / "media"),
            "DJANGO_DEBUG": "1", "UJIWEB_PROCESSING_QUEUE": QUEUE,
            "UJIWEB_RUN_SWEEP_SECONDS": "1", "UJIWEB_RUN_REQUEUE_SECONDS": "2"}  # fmt: skip

    def manage(*args: str) -> None:
        out = subprocess.run([sys.executable, "manage.py", *args], cwd=ROOT, env=env,
                             capture_output=True, text=True, timeout=300)  # fmt: skip
        assert out.returncode == 0, out.stdout + out.stderr

    manage("migrate", "--noinput")
    manage("demo", "--no-process")  # uploads a session; its task goes to the SQLite broker
    with sqlite3.connect(tmp_path / "celery-broker.sqlite3") as broker:
        assert broker.execute("DELETE FROM kombu_message").rowcount == 1  # the broker lost it
    log = (tmp_path / "worker.log").open("wb")
    worker_process = subprocess.Popen(
        [sys.executable, "-m", "celery", "-A", "ujiweb", "worker", "-Q", QUEUE, "-c", "1",
         "--without-gossip", "--without-mingle", "-l", "info"],
        cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    try:

        def status() -> str | None:
            with sqlite3.connect(tmp_path / "ujiweb.sqlite3") as db:
                row = db.execute("SELECT status FROM processing_processingrun").fetchone()
            return row[0] if row and row[0] in ("succeeded", "failed") else None

        assert wait_for(status, timeout=180, interval=0.5, what="the run") == "succeeded", (
            tmp_path / "worker.log"
        ).read_text()
    finally:
        worker_process.terminate()
        worker_process.wait(timeout=60)
        log.close()
