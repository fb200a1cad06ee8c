"""A person's way through the pages in headless Chromium, with a real worker.

Log in, upload a simulated session in the one form, watch the progress bar to the end, open
the trial page and find the drawn curves, the repetitions and the 3D view, download the
session's bundle and look inside it. Screenshots go to ``test-artifacts/browser/``.
"""

from __future__ import annotations

import json
import re
import zipfile

import pytest
from django.urls import reverse

from ujiweb.labs.models import Role
from ujiweb.processing.models import RunStatus
from ujiweb.studies.models import Session

pytestmark = [pytest.mark.browser, pytest.mark.integration]

RUN_TIMEOUT_MS = 120_000


@pytest.fixture
def contributor(make_user, make_lab):
    user = make_user("alice")
    make_lab("Hand Lab", {user: Role.CONTRIBUTOR})
    return user


def _record_progress(page) -> list[dict]:
    """Every answer of the status endpoint the page polls, across the page's reloads."""
    seen: list[dict] = []

    def handle(route):
        response = route.fetch()
        seen.append(response.json())
        route.fulfill(response=response)

    page.route(re.compile(r"/status\.json$"), handle)
    return seen


def _fill_upload_form(page, sim_files, gap_task) -> None:
    page.select_option("select[name=subject]", "")
    page.fill("input[name=subject_code]", "B01")
    page.fill("input[name=hand_length_mm]", "182")
    page.fill("input[name=protocol]", "SHAP")
    page.set_input_files("input[name=ref1]", str(sim_files.ref1))
    page.set_input_files("input[name=ref2]", str(sim_files.ref2))
    # Repetition 1 has a short gap in the index fingertip, filled by the worker.
    tasks = [gap_task.read_bytes(), sim_files.task.read_bytes()]
    for i, task in enumerate(tasks):
        if i:
            page.click("#add-task")
        page.set_input_files(
            f"input[name=tasks-{i}-file]",
            {"name": f"cylinder_{i + 1}.csv", "mimeType": "text/csv", "buffer": task},
        )
        page.fill(f"input[name=tasks-{i}-label]", "Cylinder grasp")
        page.select_option(f"select[name=tasks-{i}-grasp_type]", "1")
        page.fill(f"input[name=tasks-{i}-object_name]", "bottle")
        page.fill(f"input[name=tasks-{i}-repetition]", str(i + 1))


def test_a_user_uploads_a_session_watches_it_run_and_reads_its_curves(
    page, live_server, start_worker, contributor, sim_files, gap_task, artifacts, log_in
):
    start_worker()
    base = live_server.url
    log_in(page, base, "alice")
    page.screenshot(path=str(artifacts / "1-dashboard-empty.png"), full_page=True)
    polls = _record_progress(page)

    page.click("text=Upload a session")
    _fill_upload_form(page, sim_files, gap_task)
    page.screenshot(path=str(artifacts / "2-upload-form.png"), full_page=True)
    page.click("#upload-form button[type=submit]")

    page.wait_for_url(re.compile(r"/sessions/[0-9a-f-]+/$"))
    session = Session.objects.get(subject__code="B01")
    page.screenshot(path=str(artifacts / "3-session-queued.png"), full_page=True)
    # The page reloads itself when the run ends; the badge then says how it went.
    page.wait_for_selector("#run .badge.succeeded", timeout=RUN_TIMEOUT_MS)
    run = session.runs.get()
    assert run.status == RunStatus.SUCCEEDED, run.error
    page.screenshot(path=str(artifacts / "4-session-done.png"), full_page=True)
    assert polls, "the progress bar polled the status endpoint"
    assert not polls[0]["finished"], "the page showed the run while it was queued or running"
    assert polls[-1] == {**polls[-1], "status": "succeeded", "progress": 1.0, "finished": True}
    assert [p["progress"] for p in polls] == sorted(p["progress"] for p in polls)
    assert page.locator("#reference-qc table tbody tr").count() > 10
    assert page.locator("section.gaps").count() == 2

    page.click("#trials >> text=Cylinder grasp >> nth=0")
    page.wait_for_url(re.compile(r"/trials/[0-9a-f-]+/$"))
    page.wait_for_selector("#curves[data-ready=true]", timeout=30_000)
    page.wait_for_selector("#curves[data-all-drawn=true]", timeout=30_000)
    curves = page.locator("#plot-curves")
    per_group = json.loads(curves.get_attribute("data-groups"))
    for group in ("thumb", "index", "middle", "ring", "little", "palm"):
        assert per_group[group] >= 2, per_group
    # Plotly drew one legend entry (in each group's figure) and one line per trace.
    n_traces = sum(per_group.values())
    assert curves.locator(".curve-plot").count() == len(per_group)
    assert curves.locator("g[class^=legend] .traces").count() == n_traces
    assert curves.locator(".scatterlayer .trace").count() == n_traces
    # The index row shades the 6 frames whose angles use the filled fingertip.
    assert "6 frames use gap-filled markers" in curves.locator("[data-group=index]").inner_text()
    shaded = page.evaluate(
        """() => Object.fromEntries(Array.from(document.querySelectorAll('.curve-row'),
            (row) => [row.dataset.group, row.querySelector('.curve-plot').layout.shapes
                .filter((s) => s.type === 'rect').length]))"""
    )
    assert shaded == {**dict.fromkeys(per_group, 0), "index": 1}, shaded  # one run
    first_curve_ms = page.evaluate(
        "() => performance.getEntriesByName('uji:firstCurve')[0].startTime"
    )
    assert first_curve_ms > 0
    page.screenshot(path=str(artifacts / "5-trial-curves.png"), full_page=False)

    page.locator("#repetitions").scroll_into_view_if_needed()
    page.wait_for_selector("#plot-repetitions[data-traces]")
    # Two repetitions, the SD band (two edges) and the mean.
    assert page.get_attribute("#plot-repetitions", "data-traces") == "5"
    page.select_option("#rep-angle", "pip3_flexion")

    page.locator("#view3d").scroll_into_view_if_needed()
    page.wait_for_selector("#plot-3d[data-frames]")
    page.locator("#frame-slider").fill("50")
    page.wait_for_function(
        "() => document.getElementById('frame-label').textContent.startsWith('frame 51 ')"
    )
    # The curves show the 3D view's frame as a line in every row (frame 51 of a 100 Hz
    # trial: 0.5 s).
    page.wait_for_function(
        """() => Array.from(document.querySelectorAll('#plot-curves .curve-plot')).every((gd) => {
                   const c = gd.layout.shapes.filter((s) => s.type === 'line' && !s.label);
                   return c.length === 1 && c[0].visible === true
                       && Math.abs(c[0].x0 - 0.5) < 1e-6; })"""
    )
    page.screenshot(path=str(artifacts / "6-trial-3d.png"), full_page=True)
    assert page.errors == []

    page.goto(base + reverse("web:session", args=[session.public_id]))
    with page.expect_download() as download:
        page.click("#bundle-link")
    bundle = artifacts / download.value.suggested_filename
    download.value.save_as(bundle)
    with zipfile.ZipFile(bundle) as z:
        names = z.namelist()
    for suffix in (".mot", ".trc", "_angles.csv"):
        assert sum(n.endswith(suffix) for n in names) == 2, (suffix, names)
    assert any(n.endswith(".osim") for n in names), names

    # The trial page kept its data in Cache Storage; logging out empties it.
    cached = "async () => (await caches.keys()).filter((k) => k.startsWith('uji-')).length"
    assert page.evaluate(cached) == 1
    page.click("#logout-form button")
    page.wait_for_url(re.compile(r"/accounts/login/"))
    assert page.evaluate(cached) == 0


def test_a_file_with_problems_is_refused_on_the_form_and_nothing_is_queued(
    page, live_server, contributor, sim_files, artifacts, log_in, transactional_db
):
    base = live_server.url
    log_in(page, base, "alice")
    page.goto(base + reverse("web:upload"))
    page.fill("input[name=subject_code]", "B02")
    page.set_input_files("input[name=ref1]", str(sim_files.ref1))
    page.set_input_files("input[name=ref2]", str(sim_files.ref2))
    page.set_input_files(
        "input[name=tasks-0-file]",
        {"name": "notes.csv", "mimeType": "text/csv", "buffer": b"not,a\ncapture,at all\n"},
    )
    page.click("#upload-form button[type=submit]")
    page.wait_for_selector("#form-problems")
    page.screenshot(path=str(artifacts / "upload-refused.png"), full_page=True)
    problem = page.locator("[data-row=tasks-0] .errorlist").inner_text()
    assert "notes.csv" in problem
    assert not Session.objects.exists()


def test_a_failed_run_shows_its_error_and_runs_again_once_the_file_is_replaced(
    page, live_server, start_worker, contributor, sim_files, submit, artifacts, log_in
):
    from ujiweb.labs.models import Lab

    session = submit(contributor, Lab.objects.get(name="Hand Lab"), code="B03")
    trial = session.trials.get()
    # The stored task no longer matches what was uploaded (a damaged copy): the worker must
    # refuse it with a message, not compute on it.
    with open(trial.file.file.path, "ab") as f:
        f.write(b"damaged\n")
    start_worker()
    base = live_server.url
    log_in(page, base, "alice")
    page.goto(base + reverse("web:session", args=[session.public_id]))
    page.wait_for_selector("#run .badge.failed", timeout=RUN_TIMEOUT_MS)
    assert "does not match the SHA-256" in page.locator("#run-error").inner_text()
    page.screenshot(path=str(artifacts / "1-failed.png"), full_page=True)

    # The replace form is open on a failed run.
    page.select_option("select[name=target]", str(trial.public_id))
    page.set_input_files(
        "#replace-form input[name=file]",
        {"name": "grasp_v2.csv", "mimeType": "text/csv", "buffer": sim_files.task.read_bytes()},
    )
    page.click("#replace-form button[type=submit]")
    page.wait_for_selector("#run .badge.succeeded", timeout=RUN_TIMEOUT_MS)
    assert [r.status for r in session.runs.order_by("created_at")] == [
        RunStatus.FAILED,
        RunStatus.SUCCEEDED,
    ]
    trial.refresh_from_db()
    assert trial.file.original_name == "grasp_v2.csv"
    assert "grasp_v2.csv" in page.locator("#trials").inner_text()
    page.screenshot(path=str(artifacts / "2-replaced-and-done.png"), full_page=True)
    assert page.errors == []
