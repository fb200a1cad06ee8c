"""How many database queries each busy page and API endpoint makes, held to a bound that does
not grow with the number of trials, sessions, runs or labs shown.

The database holds a processed session whose run has six results (three tasks, two
repetitions each) and an earlier run, more sessions of the user's lab, and sessions of another
lab shared with it. A page that read each trial's result or checked each object's access on
its own (an N+1) would pass these bounds by several queries. The bounds count everything a
request makes: the browser session and the user (pages) or the token (API), the user's
memberships, the page's reads and, for the API's angles, the audit record.
"""

from __future__ import annotations

import datetime as dt

import pytest
from django.urls import reverse

from ujiweb.labs.models import Role
from ujiweb.processing import tasks
from ujiweb.processing.models import AngleSummary, ProcessingRun, RunStatus, TrialResult
from ujiweb.sharing import services as sharing
from ujiweb.studies.models import Session, Trial, Visibility

from .api.conftest import client_for

pytestmark = pytest.mark.django_db

TASKS = [("Cylinder grasp", 1), ("Pinch", 9), ("Key grip", 16)]


def _processed(user, lab, submit, sent, code: str) -> Session:
    session = submit(user, lab, code=code)
    tasks.process_run.apply(args=[sent[-1]])
    assert session.runs.get().status == RunStatus.SUCCEEDED
    return session


def _grow(session: Session) -> None:
    """Five more trials in the session's run (six: three tasks twice), each with a result and
    the summaries of the first, and an earlier succeeded run."""
    run = session.runs.get()
    first = session.trials.get()
    result = first.results.get()
    summaries = list(result.summaries.all())
    Trial.objects.filter(pk=first.pk).update(label=TASKS[0][0], grasp_type=1, repetition=1)
    for position in range(1, 6):
        label, grasp = TASKS[position // 2]
        trial = Trial.objects.create(
            session=session,
            position=position,
            file=first.file,
            label=label,
            grasp_type=grasp,
            repetition=1 + position % 2,
        )
        copy = TrialResult.objects.create(
            run=run,
            trial=trial,
            name=label,
            n_frames=result.n_frames,
            rate_hz=result.rate_hz,
            first_frame=result.first_frame,
            angles=result.angles,
            qc=result.qc,
            verdict=result.verdict,
        )
        AngleSummary.objects.bulk_create(
            AngleSummary(
                trial_result=copy,
                **{
                    f.name: getattr(s, f.name)
                    for f in AngleSummary._meta.concrete_fields
                    if f.name not in ("id", "trial_result")
                },
            )
            for s in summaries
        )
    earlier = ProcessingRun.objects.create(
        session=session, status=RunStatus.SUCCEEDED, progress=1.0, parameters=run.parameters
    )
    ProcessingRun.objects.filter(pk=earlier.pk).update(
        created_at=run.created_at - dt.timedelta(days=1)
    )


@pytest.fixture
def world(user, lab, make_user, make_lab, submit, sent):
    """The user's lab with three processed sessions (the first grown to six trials and two
    runs) and another lab sharing two sessions with it."""
    main = _processed(user, lab, submit, sent, "S01")
    _grow(main)
    for code in ("S02", "S03"):
        _processed(user, lab, submit, sent, code)
    owner = make_user("olga")
    other = make_lab("Sharing Lab", {owner: Role.MANAGER})
    for code in ("T01", "T02"):
        shared = _processed(owner, other, submit, sent, code)
        sharing.set_visibility(
            user=owner, session=shared, visibility=Visibility.LABS, shared_with=[lab]
        )
    return main


@pytest.fixture
def browser(client, user):
    client.force_login(user)
    return client


def _ok(response) -> None:
    assert response.status_code == 200, response.content[:300]


def test_the_dashboard_reads_every_session_in_a_fixed_number_of_queries(
    browser, world, django_assert_max_num_queries
):
    with django_assert_max_num_queries(9):
        _ok(browser.get(reverse("web:dashboard")))


def test_the_session_page_reads_its_trials_results_and_runs_in_a_fixed_number_of_queries(
    browser, world, django_assert_max_num_queries
):
    url = reverse("web:session", args=[world.public_id])
    with django_assert_max_num_queries(7):
        _ok(browser.get(url))


def test_the_trial_page_reads_its_repetitions_in_one_query(
    browser, world, django_assert_max_num_queries
):
    trial = world.trials.get(position=4)
    with django_assert_max_num_queries(9):  # the 9th: the trial's named events
        response = browser.get(reverse("web:trial", args=[trial.public_id]))
    _ok(response)
    assert response.context["page"].repetitions[1].trial.position == 5


def test_the_trial_data_and_the_progress_poll_make_a_few_queries(
    browser, world, django_assert_max_num_queries
):
    result = world.trials.get(position=3).results.get()
    with django_assert_max_num_queries(4):
        _ok(browser.get(reverse("web:trial-angles", args=[result.public_id])))
    envelope = reverse("web:trial-envelope", args=[result.public_id])
    with django_assert_max_num_queries(4):
        _ok(browser.get(envelope, {"bucket": 1}))
    with django_assert_max_num_queries(4):  # from the cached pyramid
        _ok(browser.get(envelope, {"bucket": 1, "start": 10, "stop": 20}))
    with django_assert_max_num_queries(5):
        _ok(browser.get(reverse("web:session-status", args=[world.public_id])))


def test_the_api_lists_trials_in_a_fixed_number_of_queries(
    user, world, django_assert_max_num_queries
):
    api = client_for(user)
    _ok(api.get("/api/v1/me/"))  # a token's first use is recorded once
    for query in ("", "?processed=true", f"?session={world.public_id}", "?label=Pinch"):
        with django_assert_max_num_queries(5):
            response = api.get(f"/api/v1/trials/{query}")
        _ok(response)
        assert response.json()["count"] >= 2


def test_the_api_angles_of_a_trial_make_a_fixed_number_of_queries(
    user, world, django_assert_max_num_queries
):
    api = client_for(user)
    _ok(api.get("/api/v1/me/"))
    trial = world.trials.get(position=2)
    url = f"/api/v1/trials/{trial.public_id}/angles/"
    with django_assert_max_num_queries(5):
        _ok(api.get(url + "?angles=mcp2_flexion,pip2_flexion"))
    # Every angle: the first request builds and stores the file (its lab, the rows), the
    # next ones read one row more than a chosen-angles answer: the stored file's.
    with django_assert_max_num_queries(9):
        _ok(api.get(url))
    for _ in range(2):
        with django_assert_max_num_queries(6):
            _ok(api.get(url))
