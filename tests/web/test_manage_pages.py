"""The management pages: members, a session's sharing, deletion confirmations, API tokens."""

from __future__ import annotations

import pytest
from django.core.files.storage import default_storage
from django.urls import reverse

from ujiweb.api.models import ApiToken
from ujiweb.audit.models import AuditAction, AuditEvent
from ujiweb.labs import services as labs
from ujiweb.labs.models import Role
from ujiweb.processing.tasks import process_run
from ujiweb.studies.models import Session, StoredFile, Subject, Visibility

pytestmark = pytest.mark.django_db


@pytest.fixture
def boss(client, user, lab):
    """alice, now a manager of Hand Lab, logged in."""
    labs.add_member(lab=lab, user=user, role=Role.MANAGER)
    client.force_login(user)
    return client


@pytest.fixture
def processed(user, lab, submit, sent):
    session = submit(user, lab)
    process_run.apply(args=[sent[-1]])
    return session


def test_every_member_sees_the_list_and_only_managers_the_forms(client, make_user, lab, boss):
    html = boss.get(reverse("web:lab-members", args=[lab.public_id])).content.decode()
    assert 'id="invite"' in html and "Activity log" in html
    viewer = make_user("vera")
    labs.add_member(lab=lab, user=viewer, role=Role.VIEWER)
    client.force_login(viewer)
    html = client.get(reverse("web:lab-members", args=[lab.public_id])).content.decode()
    assert 'data-member="alice"' in html and 'id="invite"' not in html
    assert client.get(reverse("web:lab-activity", args=[lab.public_id])).status_code == 403


def test_a_manager_invites_changes_a_role_and_removes(boss, make_user, lab):
    make_user("nadia")
    url = reverse("web:lab-invite", args=[lab.public_id])
    response = boss.post(url, {"who": "nadia", "role": "contributor"}, follow=True)
    assert "nadia is now a contributor of Hand Lab" in response.content.decode()
    response = boss.post(url, {"who": "nobody", "role": "viewer"})
    assert response.status_code == 422
    assert "need an account" in response.content.decode()

    boss.post(
        reverse("web:lab-member-role", args=[lab.public_id]),
        {"username": "nadia", "role": "manager"},
    )
    assert lab.memberships.get(user__username="nadia").role == Role.MANAGER
    boss.post(reverse("web:lab-member-remove", args=[lab.public_id]), {"username": "nadia"})
    assert not lab.memberships.filter(user__username="nadia").exists()
    html = boss.get(reverse("web:lab-activity", args=[lab.public_id])).content.decode()
    assert html.count('data-action="member_') == 3


def test_the_last_manager_cannot_step_down(boss, lab):
    response = boss.post(
        reverse("web:lab-member-role", args=[lab.public_id]),
        {"username": "alice", "role": "viewer"},
        follow=True,
    )
    assert "must keep at least one manager" in response.content.decode()
    assert lab.memberships.get(user__username="alice").role == Role.MANAGER


def test_a_manager_shares_a_session_with_a_lab_from_its_page(boss, make_lab, processed):
    other = make_lab("Lab B")
    page = boss.get(reverse("web:session", args=[processed.public_id])).content.decode()
    assert "Private to Hand Lab" in page
    url = reverse("web:session-sharing", args=[processed.public_id])
    assert "Lab B" in boss.get(url).content.decode()
    response = boss.post(url, {"visibility": "labs", "shared_with": [str(other.public_id)]})
    assert response.status_code == 302
    processed.refresh_from_db()
    assert processed.visibility == Visibility.LABS
    page = boss.get(reverse("web:session", args=[processed.public_id])).content.decode()
    assert "Shared by Hand Lab with Lab B" in page
    response = boss.post(url, {"visibility": "labs"})
    assert response.status_code == 422
    assert "at least one other lab" in response.content.decode()


def test_a_lab_shared_session_shows_on_the_readers_dashboard(
    client, make_user, make_lab, boss, user, processed
):
    reader = make_user("bea")
    other = make_lab("Lab B", {reader: Role.VIEWER})
    from ujiweb.sharing import services as sharing

    sharing.set_visibility(
        user=user, session=processed, visibility=Visibility.LABS, shared_with=[other]
    )
    client.force_login(reader)
    html = client.get(reverse("web:dashboard")).content.decode()
    assert 'id="shared-with-me"' in html
    assert reverse("web:session", args=[processed.public_id]) in html
    page = client.get(reverse("web:session", args=[processed.public_id])).content.decode()
    assert "Hand Lab (shared with you)" in page
    assert reverse("web:lab", args=[processed.subject.lab.public_id]) not in page
    assert reverse("web:session-sharing", args=[processed.public_id]) not in page


def test_the_deletion_page_says_what_goes_and_needs_the_code(
    boss, lab, processed, django_capture_on_commit_callbacks
):
    url = reverse("web:session-delete", args=[processed.public_id])
    html = boss.get(url).content.decode()
    n_files = StoredFile.objects.filter(session=processed).count()
    assert "This cannot be undone" in html
    assert f"{n_files} stored files" in html
    response = boss.post(url, {"confirm": "wrong"})
    assert response.status_code == 422 and Session.objects.filter(pk=processed.pk).exists()
    names = list(StoredFile.objects.filter(session=processed).values_list("file", flat=True))
    with django_capture_on_commit_callbacks(execute=True):
        response = boss.post(url, {"confirm": "S01"}, follow=True)
    assert "Deleted session S01 2026-03-02 for good" in response.content.decode()
    assert not Session.objects.filter(pk=processed.pk).exists()
    assert not any(default_storage.exists(n) for n in names)
    assert AuditEvent.objects.filter(action=AuditAction.SESSION_DELETED).count() == 1


def test_a_subject_is_deleted_from_its_confirmation_page(boss, processed):
    url = reverse("web:subject-delete", args=[processed.subject.public_id])
    assert "the subject S01 and its 1 session" in boss.get(url).content.decode()
    boss.post(url, {"confirm": "S01"})
    assert not Subject.objects.exists()


def test_contributors_see_no_delete_or_sharing_page(client, user, lab, processed):
    client.force_login(user)  # contributor
    for name in ("web:session-delete", "web:session-sharing"):
        assert client.get(reverse(name, args=[processed.public_id])).status_code == 403
    url = reverse("web:subject-delete", args=[processed.subject.public_id])
    assert client.post(url, {"confirm": "S01"}).status_code == 403
    assert Session.objects.filter(pk=processed.pk).exists()


def test_a_token_is_shown_once_and_revoked_from_the_tokens_page(client, user):
    client.force_login(user)
    response = client.post(reverse("web:tokens"), {"name": "lab PC"})
    assert response.status_code == 200
    key = response.context["new_key"]
    assert key.startswith("uji_") and key in response.content.decode()
    assert response["Cache-Control"].startswith("max-age=0")
    again = client.get(reverse("web:tokens")).content.decode()
    assert key not in again and "lab PC" in again
    token = ApiToken.objects.get(user=user)
    client.post(reverse("web:token-revoke", args=[token.public_id]))
    token.refresh_from_db()
    assert token.revoked_at is not None


def test_nobody_revokes_anothers_token_from_the_page(client, user, make_user):
    from ujiweb.api import services as tokens

    token, _ = tokens.create_token(user=make_user("eve"), name="eve's")
    client.force_login(user)
    assert client.post(reverse("web:token-revoke", args=[token.public_id])).status_code == 404
    token.refresh_from_db()
    assert token.revoked_at is None
