"""Time limits of a run grow with its input, and its task is published with them."""

from __future__ import annotations

import json

import pytest

from ujiweb.celery import app as celery_app
from ujiweb.processing import limits

from .conftest import QUEUE

pytestmark = pytest.mark.django_db(transaction=True)


def test_the_limits_are_a_base_plus_a_share_per_megabyte_and_the_hard_one_comes_later(settings):
    settings.UJIWEB_RUN_TIME_LIMIT_BASE_SECONDS = 300
    settings.UJIWEB_RUN_TIME_LIMIT_SECONDS_PER_MB = 10
    settings.UJIWEB_RUN_TIME_LIMIT_GRACE_SECONDS = 60

    small, large = limits.time_limits(0), limits.time_limits(46_000_000)

    assert (small.soft_s, small.hard_s) == (300, 360)
    assert (large.soft_s, large.hard_s) == (300 + 460, 300 + 460 + 60)


def test_the_limits_of_a_run_count_the_bytes_of_every_file_it_reads(user, lab, submit, sent):
    run = submit(user, lab).runs.get()
    session = run.session
    sizes = [session.ref1.size, session.ref2.size] + [t.file.size for t in session.trials.all()]

    assert limits.limits_of(run) == limits.time_limits(sum(sizes))


def test_the_message_names_the_limit_and_the_input_size():
    text = limits.message(limits.TimeLimits(input_bytes=12_300_000, soft_s=423.0, hard_s=483.0))

    assert "423 s" in text and "12.3 MB" in text


@pytest.mark.integration
def test_an_uploads_task_reaches_the_broker_with_its_time_limits(user, lab, submit):
    run = submit(user, lab).runs.get()  # its task is published on commit
    expected = limits.limits_of(run)

    with celery_app.connection_for_read() as conn:
        messages = iter(lambda: conn.default_channel.basic_get(QUEUE, no_ack=True), None)
        ours = [m for m in messages if json.loads(m.body)[0] == [run.pk]]
    assert len(ours) == 1
    assert ours[0].headers["task"] == "processing.process_run"
    assert ours[0].headers["timelimit"] == [expected.hard_s, expected.soft_s]
    run.refresh_from_db()
    assert run.published_at is not None
