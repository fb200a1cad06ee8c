"""The trial and session pages in headless Chromium: the curves keep their height, the 3D
view is framed on the hand, the page fits a phone, the summary downloads as CSV, and a
contributor edits labels, re-runs with other options and adds a forgotten task.

A processed simulated session with two repetitions of one task is opened as its contributor;
runs queued from the pages are recorded, not computed. Screenshots go to
``test-artifacts/browser/``.
"""

from __future__ import annotations

import pytest
from django.urls import reverse

from ujiweb.labs.models import Role
from ujiweb.processing.tasks import process_run
from ujiweb.studies.services import TrialUpload

pytestmark = [pytest.mark.browser, pytest.mark.integration]

#: Pixel height of each group's plot area (the y axis of its row's figure), by row.
ROW_HEIGHTS = """() => Array.from(document.querySelectorAll('#plot-curves .curve-plot'),
    (gd) => Math.round(gd._fullLayout.yaxis._length))"""

#: Where each row's plot ends and its legend starts, as a fraction of its figure's width.
LEGEND_AT = """() => Array.from(document.querySelectorAll('#plot-curves .curve-plot'),
    (gd) => [gd._fullLayout.xaxis.domain[1], Math.round(gd._fullLayout.legend.x * 1000) / 1000])"""
#: Whether every row's plot ends at ``share`` of its figure's width.
LEGENDS_MOVED = """(share) => Array.from(document.querySelectorAll('#plot-curves .curve-plot'))
    .every((gd) => gd._fullLayout.xaxis.domain[1] === share)"""


@pytest.fixture
def contributor(make_user, make_lab, transactional_db):
    user = make_user("alice")
    make_lab("Hand Lab", {user: Role.CONTRIBUTOR})
    return user


@pytest.fixture
def processed(contributor, submit, sent, sim_files):
    """A processed session whose two trials are repetitions of one cylinder grasp."""
    lab = contributor.memberships.get().lab
    _, _, first = sim_files.uploads(task_name="cylinder_1.csv")
    _, _, second = sim_files.uploads(task_name="cylinder_2.csv")
    trials = [
        TrialUpload(file=first, label="Cylinder grasp", grasp_type=1, repetition=1),
        TrialUpload(file=second, label="Cylinder grasp", grasp_type=1, repetition=2),
    ]
    session = submit(contributor, lab, code="T01", trials=trials)
    process_run.apply(args=[sent[-1]])
    return session


def _resize(page, size: dict) -> None:
    """Resize the window and wait until Plotly has resized every row's curves to it (it does
    so a moment after the window's resize event, and says so with a relayout event)."""
    page.evaluate(
        """() => { const plots = document.querySelectorAll('#plot-curves .curve-plot');
                   window.relayouts = Array.from(plots, () => 0);
                   plots.forEach((plot, i) =>
                       plot.on('plotly_relayout', () => { window.relayouts[i] += 1; })); }"""
    )
    page.set_viewport_size(size)
    page.wait_for_function("() => window.relayouts.every((n) => n > 0)")


def _open_trial(page, base, session, log_in) -> None:
    log_in(page, base, "alice")
    trial = session.trials.get(position=0)
    page.goto(base + reverse("web:trial", args=[trial.public_id]))
    page.wait_for_selector("#curves[data-all-drawn=true]")


def test_every_group_keeps_its_height_after_the_3d_view_loads_and_the_window_resizes(
    page, live_server, processed, artifacts, log_in
):
    _open_trial(page, live_server.url, processed, log_in)
    before = page.evaluate(ROW_HEIGHTS)
    assert len(before) >= 6 and min(before) >= 200, before
    figure_height = page.locator("#plot-curves").bounding_box()["height"]

    page.locator("#view3d").scroll_into_view_if_needed()
    page.wait_for_selector("#plot-3d[data-frames]")
    scroll_after_3d = page.evaluate("() => window.scrollY")
    assert {tuple(at) for at in page.evaluate(LEGEND_AT)} == {(0.8, 0.815)}
    for size in ({"width": 1000, "height": 800}, {"width": 1280, "height": 900}):
        _resize(page, size)
    page.screenshot(path=str(artifacts / "after-resize.png"), full_page=True)
    assert {tuple(at) for at in page.evaluate(LEGEND_AT)} == {(0.8, 0.815)}

    assert page.evaluate(ROW_HEIGHTS) == before
    assert page.locator("#plot-curves").bounding_box()["height"] == figure_height
    # The 3D view stays where the reader scrolled to: nothing above it changed height.
    assert page.evaluate("() => window.scrollY") == scroll_after_3d
    assert page.errors == []


def test_every_rows_legend_moves_when_the_window_crosses_the_narrow_width(
    page, live_server, processed, log_in
):
    _open_trial(page, live_server.url, processed, log_in)
    assert {tuple(at) for at in page.evaluate(LEGEND_AT)} == {(0.8, 0.815)}
    page.set_viewport_size({"width": 600, "height": 800})
    page.wait_for_function(LEGENDS_MOVED, arg=0.6)
    assert {tuple(at) for at in page.evaluate(LEGEND_AT)} == {(0.6, 0.615)}
    page.set_viewport_size({"width": 1280, "height": 900})
    page.wait_for_function(LEGENDS_MOVED, arg=0.8)
    assert {tuple(at) for at in page.evaluate(LEGEND_AT)} == {(0.8, 0.815)}
    assert page.errors == []


#: The scene's axis ranges (mm) and the markers of the frame shown, from the 3D figure.
SCENE = """() => {
    const gd = document.getElementById('plot-3d');
    const scene = gd._fullLayout.scene;
    const markers = gd.data[1];
    return { ranges: ['xaxis', 'yaxis', 'zaxis'].map((a) => scene[a].range),
             points: markers.x.map((x, i) => [x, markers.y[i], markers.z[i]]) };
}"""


def test_the_3d_view_is_framed_on_the_hand_and_follows_it(
    page, live_server, processed, artifacts, log_in
):
    _open_trial(page, live_server.url, processed, log_in)
    page.locator("#view3d").scroll_into_view_if_needed()
    page.wait_for_selector("#plot-3d[data-frames]")
    for frame in ("0", "150", "290"):
        page.locator("#frame-slider").fill(frame)
        page.wait_for_function(
            f"() => document.getElementById('frame-label').textContent"
            f".startsWith('frame {int(frame) + 1} ')"
        )
        page.wait_for_function(
            "(k) => { const gd = document.getElementById('plot-3d');"
            " return gd.data[1].x.length && document.getElementById('frame-slider').value === k; }",
            arg=frame,
        )
        scene = page.evaluate(SCENE)
        page.locator("#view3d").screenshot(path=str(artifacts / f"frame-{frame}.png"))
        sizes = [hi - lo for lo, hi in scene["ranges"]]
        # A cube about as large as a hand (a hand is about 20 cm long), not the volume of
        # the whole capture, holding every marker of the frame.
        assert max(sizes) - min(sizes) < 1e-6 and 150 < sizes[0] < 400, sizes
        for point in scene["points"]:
            for (lo, hi), v in zip(scene["ranges"], point, strict=True):
                assert v is None or lo <= v <= hi, (point, scene["ranges"])
    assert page.errors == []


def test_the_trial_page_fits_a_420_pixel_wide_screen(
    page, live_server, processed, artifacts, log_in
):
    page.set_viewport_size({"width": 420, "height": 860})
    _open_trial(page, live_server.url, processed, log_in)
    page.locator("#view3d").scroll_into_view_if_needed()
    page.wait_for_selector("#plot-3d[data-frames]")
    page.locator("#view3d").screenshot(path=str(artifacts / "view3d-420.png"))
    page.locator("#curves").scroll_into_view_if_needed()
    page.screenshot(path=str(artifacts / "curves-420.png"))
    page.locator("#summaries").scroll_into_view_if_needed()
    page.screenshot(path=str(artifacts / "trial-420.png"), full_page=True)
    width = page.evaluate("() => document.documentElement.scrollWidth")
    assert width <= 420, f"the page is {width} px wide: it scrolls sideways"
    # The curves keep their rows' height, and the legends keep to the figure: in every row
    # they take a larger share of its width.
    assert min(page.evaluate(ROW_HEIGHTS)) >= 200
    assert {tuple(at) for at in page.evaluate(LEGEND_AT)} == {(0.6, 0.615)}
    box = page.locator("#plot-curves").bounding_box()
    assert box["x"] >= 0 and box["x"] + box["width"] <= 420
    page.goto(live_server.url + reverse("web:session", args=[processed.public_id]))
    page.screenshot(path=str(artifacts / "session-420.png"), full_page=True)
    assert page.evaluate("() => document.documentElement.scrollWidth") <= 420
    assert page.errors == []


def test_the_summary_table_downloads_as_csv_from_the_trial_page(
    page, live_server, processed, artifacts, log_in
):
    _open_trial(page, live_server.url, processed, log_in)
    with page.expect_download() as download:
        page.click("#summary-csv")
    path = artifacts / download.value.suggested_filename
    download.value.save_as(path)
    assert path.name.endswith("_summary.csv")
    lines = path.read_text().splitlines()
    assert lines[0].startswith("angle,group,minimum,maximum,mean,")
    shown = page.locator("#summaries tbody tr").count()
    assert len(lines) - 1 == shown > 20


def test_a_contributor_edits_a_trials_labels_on_the_trial_page(
    page, live_server, processed, log_in
):
    _open_trial(page, live_server.url, processed, log_in)
    page.click("#edit-labels summary")
    page.fill("input[name=labels-label]", "Power grasp")
    page.select_option("select[name=labels-grasp_type]", "2")
    page.fill("input[name=labels-object_name]", "jar")
    page.fill("input[name=labels-repetition]", "4")
    page.click("#labels-form button[type=submit]")
    page.wait_for_selector(".messages")
    assert "labels were saved" in page.inner_text(".messages")
    assert page.inner_text("h1").startswith("Power grasp")
    assert "object: jar" in page.inner_text(".lede")
    trial = processed.trials.get(position=0)
    assert (trial.label, trial.grasp_type, trial.object_name, trial.repetition) == (
        "Power grasp",
        2,
        "jar",
        4,
    )

    # A label cannot be emptied: the form says so and the trial keeps its labels.
    page.click("#edit-labels summary")
    page.fill("input[name=labels-label]", "")
    page.click("#labels-form button[type=submit]")
    page.wait_for_selector("#labels-form .errorlist")
    trial.refresh_from_db()
    assert trial.label == "Power grasp"
    assert [e for e in page.errors if "status of 422" not in e] == []


def test_a_contributor_re_runs_a_session_with_other_options_from_the_session_page(
    page, live_server, processed, sent, log_in
):
    log_in(page, live_server.url, "alice")
    page.goto(live_server.url + reverse("web:session", args=[processed.public_id]))
    page.click("#run .run-actions summary")
    assert page.input_value("input[name=rerun-max_gap]") == str(processed.max_gap)
    page.fill("input[name=rerun-lowpass_hz]", "6")
    page.select_option("select[name=rerun-cmc34]", "interpolate")
    page.fill("input[name=rerun-max_gap]", "3")
    page.click("#rerun-form button[type=submit]")
    page.wait_for_selector(".messages")
    assert "queued again" in page.inner_text(".messages")
    processed.refresh_from_db()
    assert (processed.lowpass_hz, processed.cmc34, processed.max_gap) == (6.0, "interpolate", 3)
    run = processed.runs.latest("created_at")
    assert sent[-1] == run.pk
    assert (run.parameters["lowpass_hz"], run.parameters["max_gap"]) == (6.0, 3)
    assert page.errors == []


def test_a_contributor_adds_a_forgotten_task_to_a_session(
    page, live_server, processed, sim_files, sent, log_in
):
    log_in(page, live_server.url, "alice")
    page.goto(live_server.url + reverse("web:session", args=[processed.public_id]))
    page.click("#add-task summary")
    page.set_input_files(
        "input[name=add-file]",
        {"name": "key_pinch.csv", "mimeType": "text/csv", "buffer": sim_files.task.read_bytes()},
    )
    page.fill("input[name=add-label]", "Key pinch")
    page.fill("input[name=add-repetition]", "1")
    page.click("#add-task-form button[type=submit]")
    page.wait_for_selector(".messages")
    assert "task was added" in page.inner_text(".messages")
    assert "Key pinch" in page.inner_text("#trials")
    added = processed.trials.get(position=2)
    assert added.file.original_name == "key_pinch.csv"
    assert sent[-1] == processed.runs.latest("created_at").pk
    assert page.errors == []
