"""The upload form's progress bar in headless Chromium, and the form without JavaScript.

With JavaScript the page sends the form itself to show how far the upload is, then shows what
the server answered as the browser would: the session page, or the form with its problems.
The upload is slowed down through the DevTools protocol so that the bar has time to move.
"""

from __future__ import annotations

import re

import pytest
from django.urls import reverse

from ujiweb.labs.models import Role
from ujiweb.studies.models import Session

pytestmark = [pytest.mark.browser]

UPLOAD_BYTES_PER_S = 150_000  # the form of these tests is about 400 kB


@pytest.fixture
def contributor(make_user, make_lab):
    user = make_user("alice")
    make_lab("Hand Lab", {user: Role.CONTRIBUTOR})
    return user


def _fill(page, sim_files, *, code: str, ref1=None) -> None:
    page.select_option("select[name=subject]", "")
    page.fill("input[name=subject_code]", code)
    page.set_input_files("input[name=ref1]", ref1 or str(sim_files.ref1))
    page.set_input_files("input[name=ref2]", str(sim_files.ref2))
    page.set_input_files("input[name=tasks-0-file]", str(sim_files.task))
    page.fill("input[name=tasks-0-label]", "Cylinder grasp")
    page.fill("input[name=tasks-0-repetition]", "1")


def _record_progress(page) -> list[tuple[str | None, bool, str]]:
    """(value, hidden, text) of the progress bar and its text at every change, until the page
    is left."""
    seen: list[tuple[str | None, bool, str]] = []
    page.expose_function(
        "uploadSeen", lambda value, hidden, text: seen.append((value, hidden, text))
    )
    page.evaluate(
        """() => {
            const bar = document.getElementById('upload-bar');
            const status = document.getElementById('upload-status');
            const note = () => window.uploadSeen(
                bar.getAttribute('value'), bar.hidden, status.textContent);
            const watch = new MutationObserver(note);
            watch.observe(bar, { attributes: true });
            watch.observe(status, { childList: true, characterData: true, subtree: true });
        }"""
    )
    return seen


def _slow_upload(page) -> None:
    cdp = page.context.new_cdp_session(page)
    cdp.send("Network.enable")
    cdp.send(
        "Network.emulateNetworkConditions",
        {
            "offline": False,
            "latency": 0,
            "downloadThroughput": -1,
            "uploadThroughput": UPLOAD_BYTES_PER_S,
        },
    )


def test_the_upload_shows_its_progress_and_ends_on_the_session_page(
    page, live_server, contributor, sim_files, sent, artifacts, log_in, transactional_db
):
    base = live_server.url
    log_in(page, base, "alice")
    page.goto(base + reverse("web:upload"))
    assert page.locator("#upload-bar").is_hidden()
    _fill(page, sim_files, code="P01")
    seen = _record_progress(page)
    _slow_upload(page)
    page.click("#upload-form button[type=submit]")
    page.wait_for_selector("#upload-bar:not([hidden])")
    assert page.locator("#upload-form button[type=submit]").is_disabled()
    page.wait_for_function(
        "() => /^Uploading \\S+ of \\S+ kB, \\d+ %$/.test("
        "document.getElementById('upload-status').textContent)"
    )
    page.screenshot(path=str(artifacts / "uploading.png"), full_page=True)

    page.wait_for_url(re.compile(r"/sessions/[0-9a-f-]+/$"))
    session = Session.objects.get(subject__code="P01")
    assert page.url == base + reverse("web:session", args=[session.public_id])
    assert "the session is queued" in page.locator(".messages").inner_text()
    assert sent == [session.runs.get().pk]

    values = [int(v) for v, hidden, _ in seen if v is not None and not hidden]
    assert values == sorted(values), values
    assert any(0 < v < 100 for v in values), values
    assert values[-1] == 100, values
    texts = [t for _, _, t in seen]
    assert any(re.fullmatch(r"Uploading [\d.]+ of [\d.]+ kB, \d+ %", t) for t in texts), texts
    assert texts[-1] == "Checking the files…", texts
    assert page.errors == []


def test_a_problem_found_on_the_server_shows_on_the_form_the_page_sent(
    page, live_server, contributor, sim_files, sent, artifacts, log_in, transactional_db
):
    base = live_server.url
    log_in(page, base, "alice")
    page.goto(base + reverse("web:upload"))
    broken = {"name": "flat.csv", "mimeType": "text/csv", "buffer": b"no,markers\n1,2\n"}
    _fill(page, sim_files, code="P02", ref1=broken)
    seen = _record_progress(page)
    page.click("#upload-form button[type=submit]")

    page.wait_for_selector("#form-problems")
    page.screenshot(path=str(artifacts / "refused.png"), full_page=True)
    assert page.url == base + reverse("web:upload")
    assert "flat.csv" in page.locator("[data-field=ref1]").inner_text()
    assert seen and seen[-1][0] == "100"
    assert not Session.objects.exists()
    assert sent == []
    # The returned page's own script runs: its form adds rows and sends itself again.
    page.click("#add-task")
    assert page.locator("input[name=tasks-1-file]").count() == 1
    # Chromium reports the request's 422 on the console; nothing else went wrong.
    assert [e for e in page.errors if "status of 422" not in e] == []


def test_a_lost_connection_keeps_the_files_and_the_form_can_be_sent_again(
    page, live_server, contributor, sim_files, sent, log_in, transactional_db
):
    base = live_server.url
    log_in(page, base, "alice")
    page.goto(base + reverse("web:upload"))
    _fill(page, sim_files, code="P03")
    upload = re.compile(re.escape(reverse("web:upload")) + "$")
    page.route(upload, lambda route: route.abort("connectionreset"))
    button = page.locator("#upload-form button[type=submit]")
    button.click()

    status = page.locator("#upload-status")
    page.wait_for_function(
        "() => document.getElementById('upload-status').textContent.includes('lost')"
    )
    assert "Your files are still chosen" in status.inner_text()
    assert button.is_enabled() and button.inner_text() == "Check and upload"
    assert page.locator("#upload-bar").is_hidden()
    for name in ("ref1", "ref2", "tasks-0-file"):
        assert page.eval_on_selector(f"input[name='{name}']", "e => e.files.length") == 1
    assert not Session.objects.exists()

    page.unroute(upload)
    button.click()
    page.wait_for_url(re.compile(r"/sessions/[0-9a-f-]+/$"))
    assert Session.objects.filter(subject__code="P03").exists()
    # Chromium reports the refused request itself on the console; nothing else went wrong.
    assert [e for e in page.errors if "ERR_CONNECTION_RESET" not in e] == []


def test_without_javascript_the_form_is_sent_by_the_browser(
    browser, live_server, contributor, sim_files, sent, artifacts, log_in, transactional_db
):
    context = browser.new_context(java_script_enabled=False)
    page = context.new_page()
    try:
        base = live_server.url
        log_in(page, base, "alice")
        page.goto(base + reverse("web:upload"))
        _fill(page, sim_files, code="P04")
        page.click("#upload-form button[type=submit]")
        page.wait_for_url(re.compile(r"/sessions/[0-9a-f-]+/$"))
        assert "the session is queued" in page.locator(".messages").inner_text()
        assert Session.objects.filter(subject__code="P04").exists()
        page.screenshot(path=str(artifacts / "session.png"), full_page=True)
    finally:
        context.close()
