"""Running a lab in headless Chromium: a manager adds a member by email, shares a session with
another lab, whose member finds it on their dashboard; the manager
creates an API token that the API accepts, then deletes the session after its confirmation
page. Screenshots go to ``test-artifacts/browser/``.
"""

from __future__ import annotations

import pytest
import requests

from ujiweb.labs.models import Role
from ujiweb.processing.tasks import process_run
from ujiweb.studies.models import Session

pytestmark = [pytest.mark.browser, pytest.mark.integration]


@pytest.fixture
def manager(make_user, make_lab, transactional_db):
    user = make_user("maria")
    make_lab("Hand Lab", {user: Role.MANAGER})
    return user


@pytest.fixture
def newcomer(make_user):
    user = make_user("nadia")
    user.email = "nadia@example.org"
    user.save()
    return user


@pytest.fixture
def reader(make_user, make_lab):
    user = make_user("ruth")
    make_lab("Reading Lab", {user: Role.VIEWER})
    return user


@pytest.fixture
def processed(manager, submit, sent):
    lab = manager.memberships.get().lab
    session = submit(manager, lab, code="M01")
    process_run.apply(args=[sent[-1]])
    return session


def test_a_manager_adds_a_member_shares_a_session_and_deletes_it(
    page, browser, live_server, manager, newcomer, reader, processed, artifacts, log_in
):
    base = live_server.url
    log_in(page, base, "maria")

    page.click("text=Members")
    page.fill("input[name=who]", "nadia@example.org")
    page.select_option("#invite select[name=role]", "contributor")
    page.click("#invite button[type=submit]")
    assert "nadia is now a contributor of Hand Lab" in page.inner_text(".messages")
    assert page.locator("tr[data-member=nadia]").count() == 1
    page.screenshot(path=str(artifacts / "members.png"), full_page=True)

    page.goto(f"{base}/sessions/{processed.public_id}/")
    assert "Private to Hand Lab" in page.inner_text("#sharing")
    page.click("text=Change who reads it")
    page.check("input[name=visibility][value=labs]")
    page.get_by_label("Reading Lab").check()
    page.screenshot(path=str(artifacts / "sharing-form.png"), full_page=True)
    page.click("#sharing-form button[type=submit]")
    assert "Shared by Hand Lab with Reading Lab" in page.inner_text("#sharing")
    page.screenshot(path=str(artifacts / "shared.png"), full_page=True)

    # The reader, in a browser of their own, finds the session among those shared with them.
    other = browser.new_context()
    reader_page = other.new_page()
    log_in(reader_page, base, "ruth")
    assert "M01" in reader_page.inner_text("#shared-with-me")
    other.close()

    page.click("text=maria")  # the user name opens the API tokens page
    page.fill("input[name=name]", "uploads")
    page.click("#create-token button[type=submit]")
    key = page.input_value("#new-token-value")
    me = requests.get(f"{base}/api/v1/me/", headers={"Authorization": f"Token {key}"})
    assert me.status_code == 200 and me.json()["username"] == "maria"
    page.reload()
    assert key not in page.content(), "a token is shown once"

    page.goto(f"{base}/sessions/{processed.public_id}/")
    page.click("text=Delete the session")
    assert "This cannot be undone" in page.inner_text("#deletion-plan")
    page.screenshot(path=str(artifacts / "delete.png"), full_page=True)
    page.fill("input[name=confirm]", "M01")
    page.click("#delete-form button[type=submit]")
    assert "Deleted session M01" in page.inner_text(".messages")
    assert not Session.objects.filter(pk=processed.pk).exists()
    assert not page.errors, page.errors
