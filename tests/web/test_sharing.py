"""Sharing a session: who reads it after each visibility, embargoes, and what a manager may set."""

from __future__ import annotations

import datetime as dt

import pytest
from django.core.exceptions import PermissionDenied
from django.http import Http404
from django.utils import timezone

from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.audit.models import AuditAction, AuditEvent
from ujiweb.labs.models import Consortium, Role
from ujiweb.problems import Refused
from ujiweb.processing.models import AngleSummary
from ujiweb.processing.tasks import process_run
from ujiweb.sharing import services as sharing
from ujiweb.studies import selectors as studies
from ujiweb.studies.models import Release, Session, Visibility

pytestmark = pytest.mark.django_db


@pytest.fixture
def world(make_user, make_lab, submit, sent):
    """Lab A owns a processed session; B is in A's consortium, C is not; D has no lab."""
    w = {name: make_user(name) for name in ("manager", "viewer", "b_user", "c_user", "loner")}
    w["lab_a"] = make_lab("Lab A", {w["manager"]: Role.MANAGER, w["viewer"]: Role.VIEWER})
    w["lab_b"] = make_lab("Lab B", {w["b_user"]: Role.VIEWER})
    w["lab_c"] = make_lab("Lab C", {w["c_user"]: Role.MANAGER})
    w["consortium"] = Consortium.objects.create(name="Hands", slug="hands")
    w["consortium"].labs.set([w["lab_a"], w["lab_b"]])
    w["session"] = submit(w["manager"], w["lab_a"], code="A01")
    process_run.apply(args=[sent[-1]])
    return w


def readers(w) -> set[str]:
    """Who of the world's users reads the session, its subject, trial, result and files."""
    session = Session.objects.get(pk=w["session"].pk)
    trial = session.trials.get()
    result = trial.results.get()
    out = set()
    for name in ("manager", "viewer", "b_user", "c_user", "loner"):
        user = w[name]
        seen = [
            policy.allows(user, Action.VIEW, obj)
            for obj in (session, session.subject, trial, result, result.mot, session.ref1)
        ]
        assert len(set(seen)) == 1, f"{name} reads only part of the session: {seen}"
        if seen[0]:
            out.add(name)
    return out


def share(w, visibility, **kw):
    return sharing.set_visibility(
        user=w["manager"], session=w["session"], visibility=visibility, **kw
    )


def test_a_new_session_is_read_by_its_labs_members_only(world):
    assert world["session"].visibility == Visibility.PRIVATE
    assert readers(world) == {"manager", "viewer"}


def test_a_session_shared_with_a_lab_is_read_by_that_labs_members(world):
    share(world, Visibility.LABS, shared_with=[world["lab_b"]])
    assert readers(world) == {"manager", "viewer", "b_user"}


def test_a_consortium_session_is_read_by_the_consortiums_labs(world):
    share(world, Visibility.CONSORTIUM, consortium=world["consortium"])
    assert readers(world) == {"manager", "viewer", "b_user"}


def test_a_public_session_is_read_by_every_signed_in_user(world):
    share(world, Visibility.PUBLIC)
    assert readers(world) == {"manager", "viewer", "b_user", "c_user", "loner"}
    from django.contrib.auth.models import AnonymousUser

    assert not policy.allows(AnonymousUser(), Action.VIEW, world["session"])


def test_an_embargoed_session_opens_to_the_public_on_its_date_and_not_before(world):
    tomorrow = timezone.localdate() + dt.timedelta(days=1)
    share(world, Visibility.PRIVATE, embargo_until=tomorrow, release_to=Release.PUBLIC)
    assert readers(world) == {"manager", "viewer"}
    # The date comes: nothing is run on that day, the policy reads the date.
    Session.objects.filter(pk=world["session"].pk).update(embargo_until=timezone.localdate())
    assert readers(world) == {"manager", "viewer", "b_user", "c_user", "loner"}


def test_an_embargo_can_open_a_lab_shared_session_to_the_consortium(world):
    tomorrow = timezone.localdate() + dt.timedelta(days=1)
    share(
        world,
        Visibility.LABS,
        shared_with=[world["lab_c"]],
        consortium=world["consortium"],
        embargo_until=tomorrow,
        release_to=Release.CONSORTIUM,
    )
    assert readers(world) == {"manager", "viewer", "c_user"}
    Session.objects.filter(pk=world["session"].pk).update(embargo_until=timezone.localdate())
    assert readers(world) == {"manager", "viewer", "b_user", "c_user"}


def test_sharing_grants_reading_only(world):
    share(world, Visibility.PUBLIC)
    session = world["session"]
    for user in (world["b_user"], world["c_user"]):
        for action in (Action.CONTRIBUTE, Action.SHARE, Action.DELETE):
            with pytest.raises(PermissionDenied):
                policy.require(user, action, session)
    with pytest.raises(Http404):  # labs stay their members' own
        policy.require(world["b_user"], Action.VIEW, world["lab_a"])


def test_lists_hold_shared_sessions_once_and_their_subjects(world):
    share(world, Visibility.LABS, shared_with=[world["lab_b"], world["lab_c"]])
    b = world["b_user"]
    assert list(studies.readable_sessions(b)) == [world["session"]]
    assert [s.code for s in studies.readable_subjects(b)] == ["A01"]
    summaries = AngleSummary.objects.filter(angle="mcp2_flexion")
    assert policy.scope(b, Action.VIEW, summaries).count() == 1
    assert list(studies.readable_sessions(world["loner"])) == []


def test_only_a_manager_of_the_owning_lab_changes_the_visibility(world):
    share(world, Visibility.LABS, shared_with=[world["lab_b"]])
    for name in ("viewer", "b_user"):  # they read it
        with pytest.raises(PermissionDenied):
            sharing.set_visibility(
                user=world[name], session=world["session"], visibility=Visibility.PUBLIC
            )
    with pytest.raises(Http404):  # C does not even see it
        sharing.set_visibility(
            user=world["c_user"], session=world["session"], visibility=Visibility.PUBLIC
        )
    assert Session.objects.get(pk=world["session"].pk).visibility == Visibility.LABS


@pytest.mark.parametrize(
    ("visibility", "kwargs", "field", "words"),
    [
        ("everyone", {}, "visibility", "must be one of"),
        (Visibility.LABS, {}, "shared_with", "at least one other lab"),
        (Visibility.CONSORTIUM, {}, "consortium", "Choose the consortium"),
        (Visibility.PUBLIC, {"embargo": 3, "release_to": "public"}, "embargo_until", "already"),
        (Visibility.PRIVATE, {"embargo": -1, "release_to": "public"}, "embargo_until", "future"),
        (Visibility.PRIVATE, {"embargo": 3}, "release_to", "consortium or the public"),
        (Visibility.PRIVATE, {"release_to": "public"}, "embargo_until", "date"),
    ],
)
def test_a_visibility_that_cannot_work_is_refused_with_the_reason(
    world, visibility, kwargs, field, words
):
    days = kwargs.pop("embargo", None)
    if days is not None:
        kwargs["embargo_until"] = timezone.localdate() + dt.timedelta(days=days)
    with pytest.raises(Refused) as rejected:
        share(world, visibility, **kwargs)
    assert any(p.field == field and words in p.message for p in rejected.value.problems), (
        rejected.value.problems
    )
    assert Session.objects.get(pk=world["session"].pk).visibility == Visibility.PRIVATE


def test_a_consortium_the_lab_is_not_in_is_refused(world):
    other = Consortium.objects.create(name="Elsewhere", slug="elsewhere")
    other.labs.set([world["lab_c"]])
    with pytest.raises(Refused) as rejected:
        share(world, Visibility.CONSORTIUM, consortium=other)
    assert "not a member of the consortium Elsewhere" in str(rejected.value)


def test_a_visibility_change_is_in_the_audit_log_with_before_and_after(world):
    share(world, Visibility.LABS, shared_with=[world["lab_b"]])
    share(world, Visibility.LABS, shared_with=[world["lab_b"]])  # no change, no event
    event = AuditEvent.objects.get(action=AuditAction.VISIBILITY_CHANGED)
    assert event.actor == world["manager"] and event.lab == world["lab_a"]
    assert event.object_id == world["session"].public_id
    assert event.details["before"]["visibility"] == "private"
    assert event.details["after"] == {
        "visibility": "labs",
        "shared_with": ["Lab B"],
        "consortium": None,
        "embargo_until": None,
        "release_to": None,
    }


def test_going_private_again_forgets_the_shared_labs(world):
    share(world, Visibility.LABS, shared_with=[world["lab_b"]])
    share(world, Visibility.PRIVATE)
    assert not world["session"].shared_with.exists()
    assert readers(world) == {"manager", "viewer"}
