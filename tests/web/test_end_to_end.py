"""End to end with real worker processes and the configured broker (Redis in the test command).

The session is uploaded through the upload form with Django's test client; the worker is a
``celery worker`` subprocess on the test database, so it sees only committed rows.
"""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from django.conf import settings
from django.urls import reverse

from kinematics import pipeline
from ujiweb.celery import app as celery_app
from ujiweb.processing import formats
from ujiweb.processing.formats import round_values
from ujiweb.processing.models import ProcessingRun, RunStatus, TrialResult
from ujiweb.studies.models import Session, StoredFile

from .conftest import QUEUE, wait_for, write_sim

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]

RUN_TIMEOUT_S = 120


def form_data(lab, sim_files, *, tasks=None, **overrides) -> dict:
    """What the upload form posts: a new subject, Ref1, Ref2 and the task rows."""
    ref1, ref2, task = sim_files.uploads()
    tasks = tasks if tasks is not None else [task]
    data = {
        "lab": lab.pk,
        "subject": "",
        "subject_code": "E2E-01",
        "sex": "female",
        "handedness": "right",
        "hand_length_mm": "183",
        "date": "2026-05-04",
        "protocol": "SHAP",
        "ref1": ref1,
        "ref2": ref2,
        "side": "auto",
        "cmc34": "auto",
        "max_gap": "10",
        "lowpass_hz": "",
        "profile": "",
        "tasks-TOTAL_FORMS": str(len(tasks)),
        "tasks-INITIAL_FORMS": "0",
        "tasks-MIN_NUM_FORMS": "0",
        "tasks-MAX_NUM_FORMS": "1000",
    }
    for i, f in enumerate(tasks):
        data |= {
            f"tasks-{i}-file": f,
            f"tasks-{i}-label": f"Cylinder grasp {i + 1}",
            f"tasks-{i}-grasp_type": "1",
            f"tasks-{i}-object_name": "bottle",
            f"tasks-{i}-repetition": str(i + 1),
        }
    return data | overrides


def finished(run_id: int) -> ProcessingRun | None:
    run = ProcessingRun.objects.get(pk=run_id)
    return run if run.status in (RunStatus.SUCCEEDED, RunStatus.FAILED) else None


def messages_waiting() -> int:
    with celery_app.connection_for_write() as conn:
        _, count, _ = conn.default_channel.queue_declare(
            queue=QUEUE, durable=True, auto_delete=False
        )
        return count


def test_an_uploaded_session_is_computed_by_a_worker_exactly_as_the_library_does(
    client, user, lab, sim_files, start_worker
):
    worker = start_worker()
    client.force_login(user)

    response = client.post(reverse("web:upload"), form_data(lab, sim_files))

    assert response.status_code == 302, response.content.decode()[:2000]
    session = Session.objects.get()
    run = wait_for(
        lambda: finished(session.runs.get().pk), timeout=RUN_TIMEOUT_S, what="the run to finish"
    )
    assert run.status == RunStatus.SUCCEEDED, (run.error, run.error_detail, worker.log())
    assert run.attempts == 1 and run.progress == 1.0

    ref1, ref2, task = (
        pipeline.read(p, name=p.name) for p in (sim_files.ref1, sim_files.ref2, sim_files.task)
    )
    expected = pipeline.process_session(ref1, ref2, [task], pipeline.ProcessOptions())
    result = TrialResult.objects.get(run=run)
    with result.angles.file.open("rb") as f:
        stored = formats.read_angle_table(f.read())
    angles = expected.tasks[0].angles
    assert stored.names == angles.names
    np.testing.assert_array_equal(stored.frames, angles.frames)
    np.testing.assert_array_equal(stored.values, round_values(angles.values))
    np.testing.assert_array_equal(stored.filled, angles.filled)

    # And the page's download of the bundle works on what the worker stored.
    bundle = client.get(reverse("files:bundle", args=[session.public_id]))
    assert bundle.status_code == 200


def test_an_upload_with_a_problem_creates_no_run_and_sends_nothing(client, user, lab, sim_files):
    from django.core.files.uploadedfile import SimpleUploadedFile

    client.force_login(user)
    broken = SimpleUploadedFile("ref2.csv", b"Trajectories\nnot,a,vicon,export\n")
    waiting_before = messages_waiting()

    response = client.post(reverse("web:upload"), form_data(lab, sim_files, ref2=broken))

    assert response.status_code == 422
    assert "ref2.csv" in response.content.decode()
    assert not ProcessingRun.objects.exists()
    assert not Session.objects.exists() and not StoredFile.objects.exists()
    assert messages_waiting() == waiting_before


@pytest.fixture
def long_session(tmp_path):
    """Three 60-second tasks: long enough to kill a worker in the middle of the run."""
    return write_sim(tmp_path, seed=5, duration_s=60.0)


def _kill_pool_process_mid_run(run_id: int) -> int:
    run = wait_for(
        lambda: ProcessingRun.objects.filter(pk=run_id, status=RunStatus.RUNNING).first(),
        timeout=RUN_TIMEOUT_S,
        interval=0.01,
        what="a worker to claim the run",
    )
    pid = int(run.worker.rsplit(":", 1)[1])
    os.kill(pid, signal.SIGKILL)
    return pid


def test_a_worker_process_killed_mid_run_leaves_the_run_to_be_redelivered(
    client, user, lab, long_session, start_worker
):
    worker = start_worker()
    client.force_login(user)
    tasks = [long_session.uploads(task_name=f"grasp_{i}.csv")[2] for i in range(3)]
    response = client.post(reverse("web:upload"), form_data(lab, long_session, tasks=tasks))
    assert response.status_code == 302
    run_id = ProcessingRun.objects.get().pk

    killed = _kill_pool_process_mid_run(run_id)

    run = wait_for(lambda: finished(run_id), timeout=RUN_TIMEOUT_S, what="the redelivered run")
    assert run.status == RunStatus.SUCCEEDED, (run.error, worker.log())
    assert run.attempts == 2, worker.log()
    assert int(run.worker.rsplit(":", 1)[1]) != killed
    assert run.trial_results.count() == 3
    assert "WorkerLostError" in worker.log()


@pytest.mark.skipif(
    not settings.CELERY_BROKER_URL.startswith("redis"),
    reason="redelivery after a lost machine is the Redis visibility timeout",
)
def test_a_run_survives_its_whole_worker_dying_and_another_worker_taking_over(
    client, user, lab, long_session, start_worker
):
    first = start_worker(CELERY_VISIBILITY_TIMEOUT=5, CELERY_UNACKED_RESTORE_SECONDS=1)
    client.force_login(user)
    tasks = [long_session.uploads(task_name=f"grasp_{i}.csv")[2] for i in range(3)]
    assert (
        client.post(reverse("web:upload"), form_data(lab, long_session, tasks=tasks)).status_code
        == 302
    )
    run_id = ProcessingRun.objects.get().pk

    wait_for(
        lambda: ProcessingRun.objects.filter(pk=run_id, status=RunStatus.RUNNING).exists(),
        timeout=RUN_TIMEOUT_S,
        interval=0.01,
        what="a worker to claim the run",
    )
    # The machine goes away: the main process and its pool, without any chance to clean up.
    pool = int(ProcessingRun.objects.get(pk=run_id).worker.rsplit(":", 1)[1])
    os.kill(first.proc.pid, signal.SIGKILL)
    os.kill(pool, signal.SIGKILL)
    first.proc.wait()

    second = start_worker(CELERY_VISIBILITY_TIMEOUT=5, CELERY_UNACKED_RESTORE_SECONDS=1)
    run = wait_for(lambda: finished(run_id), timeout=RUN_TIMEOUT_S, what="the restored run")
    assert run.status == RunStatus.SUCCEEDED, (run.error, second.log())
    assert run.attempts == 2
    assert run.trial_results.count() == 3
