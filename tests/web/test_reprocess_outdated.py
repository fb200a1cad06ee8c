"""Reprocessing after an upgrade: ``manage.py reprocess_outdated`` and ``queue_outdated``."""

from __future__ import annotations

import io

import pytest
from django.core.management import CommandError, call_command
from django.test import TestCase

from ujiweb.labs.models import Role
from ujiweb.processing import selectors, services
from ujiweb.processing.management.commands import reprocess_outdated
from ujiweb.processing.models import ProcessingRun, RunStatus
from ujiweb.processing.tasks import process_run
from ujiweb.processing.version import code_version

pytestmark = pytest.mark.django_db

OLD = "kinematics 0.0.1+g000000000000"


@pytest.fixture
def computed(user, lab, submit, sent):
    """A session whose only run succeeded with ``version`` (the run is marked, not
    computed: the command only reads the status and the version)."""

    def make(code: str, version: str = OLD, *, in_lab=None, status=RunStatus.SUCCEEDED):
        session = submit(user, in_lab or lab, code=code)
        session.runs.update(status=status, code_version=version, progress=1.0)
        return session

    return make


def reprocess(*args) -> str:
    out = io.StringIO()
    with TestCase.captureOnCommitCallbacks(execute=True):
        call_command("reprocess_outdated", *args, stdout=out)
    return out.getvalue()


def queued_lines(out: str) -> list[str]:
    return [line for line in out.splitlines() if line.startswith("queued ")]


def upgrade_runs(session) -> list[ProcessingRun]:
    return list(session.runs.filter(created_by__isnull=True, status=RunStatus.QUEUED))


def test_the_command_queues_only_the_sessions_computed_by_another_version(computed, sent):
    outdated = computed("S01")
    current = computed("S02", code_version())
    never = computed("S03", status=RunStatus.FAILED)
    busy = computed("S04")
    services.queue_run(session=busy, options=busy.process_options(), user=None)
    sent.clear()

    out = reprocess("--max-queued", "10")

    run = outdated.runs.order_by("-created_at").first()
    assert outdated.runs.count() == 2  # the earlier run and its results stay
    assert run.status == RunStatus.QUEUED and run.created_by is None
    assert run.stage == services.UPGRADE_STAGE
    assert run.process_options() == outdated.process_options()
    assert sent == [run.pk]
    assert current.runs.count() == 1 and never.runs.count() == 1 and busy.runs.count() == 2
    assert f"queued {run.public_id}" in out
    assert len(queued_lines(out)) == 1
    assert "1 session(s) queued" in out


def test_the_command_skips_a_session_whose_newer_run_failed_with_this_version(computed, sent):
    session = computed("S01")
    services.queue_run(session=session, options=session.process_options(), user=None)
    session.runs.filter(status=RunStatus.QUEUED).update(
        status=RunStatus.FAILED, code_version=code_version()
    )

    assert "0 session(s) queued" in reprocess()
    assert session.runs.count() == 2


def test_the_command_keeps_at_most_max_queued_upgrade_runs_in_the_queue(computed, sent):
    sessions = [computed(f"S0{i}") for i in range(1, 5)]

    first = reprocess("--max-queued", "2")
    assert "2 session(s) queued" in first
    assert [len(upgrade_runs(s)) for s in sessions] == [1, 1, 0, 0]  # oldest first

    second = reprocess("--max-queued", "2")
    assert "0 session(s) queued" in second  # both still wait for a worker
    assert services.upgrade_runs_queued() == 2

    process_run.apply(args=[upgrade_runs(sessions[0])[0].pk])
    third = reprocess("--max-queued", "2")
    assert "1 session(s) queued" in third
    assert [len(upgrade_runs(s)) for s in sessions] == [0, 1, 1, 0]


def test_an_upload_does_not_count_as_an_upgrade_run(computed, user, lab, submit, sent):
    computed("S01")
    computed("S02")
    submit(user, lab, code="S03")  # queued by its user

    assert "2 session(s) queued" in reprocess("--max-queued", "2")


def test_dry_run_lists_the_sessions_and_queues_nothing(computed, sent):
    first = computed("S01")
    second = computed("S02")
    computed("S03")
    sent.clear()

    out = reprocess("--dry-run", "--max-queued", "2")

    assert f"would queue session {first.public_id}" in out
    assert f"would queue session {second.public_id}" in out
    assert "2 session(s) would be queued now; 3 outdated in all" in out
    assert sent == []
    assert not ProcessingRun.objects.filter(status=RunStatus.QUEUED).exists()


def test_the_lab_option_restricts_the_command_to_one_lab(computed, make_lab, user, sent):
    other = make_lab("Second Lab", {user: Role.CONTRIBUTOR})
    mine = computed("S01")
    theirs = computed("S02", in_lab=other)

    out = reprocess("--lab", other.slug)

    assert len(upgrade_runs(theirs)) == 1 and upgrade_runs(mine) == []
    assert "1 session(s) queued" in out
    with pytest.raises(CommandError):
        reprocess("--lab", "no-such-lab")


def test_after_its_run_is_processed_the_session_is_no_longer_outdated(user, lab, submit, sent):
    session = submit(user, lab)
    process_run.apply(args=[sent[-1]])
    session.runs.update(code_version=OLD)
    assert list(selectors.outdated_sessions(code_version())) == [session]

    reprocess()
    process_run.apply(args=[sent[-1]])

    newest = session.runs.order_by("-created_at").first()
    assert newest.status == RunStatus.SUCCEEDED, newest.error
    assert newest.code_version == code_version()
    assert newest.trial_results.count() == 1
    assert session.runs.get(code_version=OLD).trial_results.count() == 1  # still there
    assert not selectors.outdated_sessions(code_version()).exists()
    assert "0 session(s) queued" in reprocess()


def test_follow_tops_up_until_no_outdated_session_is_left(computed, sent, monkeypatch):
    sessions = [computed(f"S0{i}") for i in range(1, 4)]
    waits: list[float] = []

    def worker_meanwhile(self, seconds):  # a worker finishes every queued run
        waits.append(seconds)
        assert len(waits) < 10, "the command did not stop"
        for run_id in ProcessingRun.objects.filter(status=RunStatus.QUEUED).values_list(
            "pk", flat=True
        ):
            process_run.apply(args=[run_id])

    monkeypatch.setattr(reprocess_outdated.Command, "_wait", worker_meanwhile)

    out = reprocess("--follow", "--max-queued", "2", "--every", "0.5")

    assert waits and set(waits) == {0.5}
    assert len(queued_lines(out)) == 3  # one line per session
    assert "3 session(s) queued" in out
    assert "0 outdated session(s) left" in out
    for s in sessions:
        assert s.runs.order_by("-created_at").first().code_version == code_version()
    assert not selectors.outdated_sessions(code_version()).exists()
