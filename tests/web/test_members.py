"""Inviting members by username or email, changing roles, removing; the audit log of it."""

from __future__ import annotations

import pytest
from django.contrib.auth import get_user_model
from django.core.exceptions import PermissionDenied

from ujiweb.audit import selectors as audit
from ujiweb.audit.models import AuditAction
from ujiweb.labs import services as labs
from ujiweb.labs.models import Role

pytestmark = pytest.mark.django_db


@pytest.fixture
def boss(make_user):
    return make_user("boss")


@pytest.fixture
def team(make_lab, boss):
    return make_lab("Team Lab", {boss: Role.MANAGER})


def test_a_manager_invites_an_existing_user_by_username_or_email(make_user, team, boss):
    make_user("Nadia")
    by_mail = make_user("omar")
    by_mail.email = "Omar@Example.org"
    by_mail.save()

    labs.invite_member(lab=team, who="nadia", role=Role.CONTRIBUTOR, by=boss)
    labs.invite_member(lab=team, who="omar@example.org ", by=boss)

    roles = dict(team.memberships.values_list("user__username", "role"))
    assert roles == {"boss": "manager", "Nadia": "contributor", "omar": "viewer"}


def test_an_unknown_person_is_refused_with_what_to_do(team, boss):
    with pytest.raises(labs.InviteError, match="need an account"):
        labs.invite_member(lab=team, who="nobody@example.org", by=boss)
    with pytest.raises(labs.InviteError, match="username or the email"):
        labs.invite_member(lab=team, who="  ", by=boss)


def test_an_email_shared_by_two_accounts_asks_for_the_username(make_user, team, boss):
    for name in ("twin1", "twin2"):
        get_user_model().objects.filter(pk=make_user(name).pk).update(email="twins@example.org")
    with pytest.raises(labs.InviteError, match="by username"):
        labs.invite_member(lab=team, who="twins@example.org", by=boss)


def test_inviting_a_member_again_says_to_change_the_role_instead(make_user, team, boss):
    make_user("vera")
    labs.invite_member(lab=team, who="vera", by=boss)
    with pytest.raises(labs.InviteError, match="already a viewer"):
        labs.invite_member(lab=team, who="vera", role=Role.MANAGER, by=boss)


def test_only_a_manager_invites(make_user, team):
    helper = make_user("carl")
    labs.add_member(lab=team, user=helper, role=Role.CONTRIBUTOR)
    make_user("dora")
    with pytest.raises(PermissionDenied):
        labs.invite_member(lab=team, who="dora", by=helper)


def test_member_changes_by_a_manager_are_in_the_audit_log(make_user, team, boss):
    vera = make_user("vera")
    labs.invite_member(lab=team, who="vera", by=boss)
    labs.add_member(lab=team, user=vera, role=Role.CONTRIBUTOR, by=boss)
    labs.remove_member(lab=team, user=vera, by=boss)
    events = list(audit.events_of(boss, team))
    assert [e.action for e in events] == [
        AuditAction.MEMBER_REMOVED,
        AuditAction.MEMBER_ROLE_CHANGED,
        AuditAction.MEMBER_ADDED,
    ]
    assert all(e.object_label == "vera" and e.actor_name == "boss" for e in events)
    assert events[1].details == {"from": "viewer", "to": "contributor"}


def test_members_who_do_not_manage_cannot_read_the_audit_log(make_user, team):
    vera = make_user("vera")
    labs.add_member(lab=team, user=vera, role=Role.CONTRIBUTOR)
    with pytest.raises(PermissionDenied):
        audit.events_of(vera, team)
