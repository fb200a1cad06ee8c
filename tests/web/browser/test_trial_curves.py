"""The trial page's curves of a minute-long trial in headless Chromium: a figure per group,
every one drawn; drawn from the min-max envelope; a zoom of any row moves every row to its
window and loads every frame of it once for all rows; named events set by clicking a curve
in any row, saved through the API, drawn on every row and removed again; a reader sees the
events but no controls.

A processed simulated session of 60 s at 100 Hz (6,000 frames: more than the plot's width
can show) is opened as a contributor of its lab, or as a viewer.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from django.urls import reverse

from tests.web.conftest import write_sim
from ujiweb.events import services as events
from ujiweb.labs.models import Role
from ujiweb.processing.tasks import process_run
from ujiweb.web import angle_meta

pytestmark = [pytest.mark.browser, pytest.mark.integration]

RATE_HZ = 100.0


@pytest.fixture(scope="module")
def minute_files(tmp_path_factory):
    return write_sim(tmp_path_factory.mktemp("minute"), seed=11, duration_s=60.0)


@pytest.fixture
def people(make_user, make_lab, transactional_db):
    alice, victor = make_user("alice"), make_user("victor")
    lab = make_lab("Hand Lab", {alice: Role.CONTRIBUTOR, victor: Role.VIEWER})
    return lab, alice, victor


@pytest.fixture
def trial(people, submit, sent, minute_files):
    lab, alice, _ = people
    session = submit(alice, lab, code="M01", files=minute_files)
    process_run.apply(args=[sent[-1]])
    trial = session.trials.get()
    assert trial.results.get().n_frames == 6000
    return trial


@pytest.fixture(autouse=True)
def patient(page):
    """A minute-long trial and plotly.js take a while on a loaded machine."""
    page.set_default_timeout(90_000)


def _open(page, base, trial, log_in, who="alice"):
    log_in(page, base, who)
    page.goto(base + reverse("web:trial", args=[trial.public_id]))
    page.wait_for_selector("#curves[data-sharp=true]")
    page.wait_for_selector("#curves[data-all-drawn=true]")


#: Each row's figure (the group's key, its trace names and its time range).
ROWS = """() => Array.from(document.querySelectorAll('#plot-curves .curve-row'), (row) => {
    const gd = row.querySelector('.curve-plot');
    return { group: row.dataset.group, traces: (gd.data || []).map((d) => d.name),
             range: gd._fullLayout ? gd._fullLayout.xaxis.range : null };
})"""

#: The number of points of every trace of every row, and the x and y of the trace named
#: ``label``.
TRACES = """(label) => {
    const figures = Array.from(document.querySelectorAll('#plot-curves .curve-plot'));
    const data = [].concat(...figures.map((gd) => gd.data));
    const t = data.find((d) => d.name === label);
    return { counts: data.map((d) => d.x.length),
             x: Array.from(t.x), y: Array.from(t.y, (v) => v === v ? v : null) };
}"""

#: Plotly.relayout of row ``i``'s figure (what a drag, a double click or a pan there does).
RELAYOUT_ROW = """([i, update]) => window.Plotly.relayout(
    document.querySelectorAll('#plot-curves .curve-plot')[i], update)"""

#: How many envelope requests of the page asked for frames ``start`` to ``stop``.
REQUESTS_OF = """(window) => performance.getEntriesByType('resource')
    .filter((r) => r.name.includes('envelope') && r.name.endsWith(window)).length"""


def test_every_group_is_drawn_as_its_own_row(page, live_server, trial, log_in):
    _open(page, live_server.url, trial, log_in)
    rows = page.evaluate(ROWS)
    # A row per group of the angle dictionary with angles in the result, in its order, each
    # with the curves of its angles in the result, in its order.
    present = set(trial.results.get().summaries.values_list("angle", flat=True))
    expected = [
        {"group": g["key"], "traces": [a["label"] for a in g["angles"] if a["name"] in present]}
        for g in angle_meta.groups()
        if any(a["name"] in present for a in g["angles"])
    ]
    assert len(expected) >= 6
    assert [{"group": r["group"], "traces": r["traces"]} for r in rows] == expected
    per_group = page.evaluate(
        "() => JSON.parse(document.getElementById('plot-curves').dataset.groups)"
    )
    assert per_group == {r["group"]: len(r["traces"]) for r in expected}
    # Each row has its legend, and a line per curve.
    for i, row in enumerate(rows):
        figure = page.locator("#plot-curves .curve-plot").nth(i)
        assert figure.locator("g[class^=legend] .traces").count() == len(row["traces"])
        assert figure.locator(".scatterlayer .trace").count() == len(row["traces"])
    marks = page.evaluate(
        "() => ['firstCurve', 'allCurves'].map((n) => performance.getEntriesByName('uji:' + n)"
        ".map((e) => e.startTime))"
    )
    first, every = marks
    assert len(first) == len(every) == 1 and 0 < first[0] <= every[0], marks
    assert page.errors == []


def test_zooming_into_a_window_of_any_row_shows_every_frame_of_it_in_every_row(
    page, live_server, trial, log_in
):
    _open(page, live_server.url, trial, log_in)
    div = page.locator("#plot-curves")
    # The whole minute is drawn from an envelope: fewer points than frames.
    assert div.get_attribute("data-decimated") == "true"
    assert int(div.get_attribute("data-bucket")) > 1
    whole = page.evaluate(TRACES, "MCP2 flexion")
    assert max(whole["counts"]) < 6000
    n_rows = len(page.evaluate(ROWS))

    # Zoom (as a drag on the plot does) the last row into 20-30 s: frames 2000 to 3000 of
    # the capture.
    page.evaluate(RELAYOUT_ROW, [n_rows - 1, {"xaxis.range": [20, 30]}])
    page.wait_for_function(
        "() => document.getElementById('plot-curves').dataset.window === '2000-3001'"
    )
    assert div.get_attribute("data-bucket") == "1"
    assert div.get_attribute("data-decimated") == "false"
    # Every row shows that window, and its frames were asked for once for all of them.
    assert [r["range"] for r in page.evaluate(ROWS)] == [[20, 30]] * n_rows
    assert page.evaluate(REQUESTS_OF, "&start=2000&stop=3001") == 1
    zoomed = page.evaluate(TRACES, "MCP2 flexion")
    assert set(zoomed["counts"]) == {1001}  # every frame of the window, in every trace
    np.testing.assert_allclose(zoomed["x"], np.arange(2000, 3001) / RATE_HZ, atol=1e-5)

    # The frames are the API's numbers (float32 on the page).
    result = trial.results.get()
    api = page.request.get(
        live_server.url + f"/api/v1/trials/{trial.public_id}/angles/?angles=mcp2_flexion"
    ).json()
    expected = np.array(
        [np.nan if v is None else v for v in api["angles"]["mcp2_flexion"]["values"][2000:3001]]
    )
    got = np.array([np.nan if v is None else v for v in zoomed["y"]])
    np.testing.assert_allclose(got, expected, atol=1e-4, equal_nan=True)
    assert result.n_frames == 6000

    # A drag across the third row from 26 s to 28 s zooms every row into that window.
    start, end = page.evaluate(AT_TIME, [26.0, 2]), page.evaluate(AT_TIME, [28.0, 2])
    page.mouse.move(start["x"], start["y"])
    page.mouse.down()
    page.mouse.move((start["x"] + end["x"]) / 2, start["y"], steps=4)
    page.mouse.move(end["x"], start["y"], steps=4)
    page.mouse.up()
    page.wait_for_function(
        "() => /^26\\d\\d-28\\d\\d$/.test(document.getElementById('plot-curves').dataset.window)"
    )
    ranges = [r["range"] for r in page.evaluate(ROWS)]
    assert all(r == ranges[0] for r in ranges), ranges
    assert abs(ranges[0][0] - 26) < 0.05 and abs(ranges[0][1] - 28) < 0.05, ranges
    assert div.get_attribute("data-bucket") == "1"

    # A pan of the second row to 25-35 s moves every row there too.
    page.evaluate(RELAYOUT_ROW, [1, {"xaxis.range[0]": 25, "xaxis.range[1]": 35}])
    page.wait_for_function(
        "() => document.getElementById('plot-curves').dataset.window === '2500-3501'"
    )
    assert [r["range"] for r in page.evaluate(ROWS)] == [[25, 35]] * n_rows
    assert page.evaluate(REQUESTS_OF, "&start=2500&stop=3501") == 1
    assert set(page.evaluate(TRACES, "MCP2 flexion")["counts"]) == {1001}

    # Back to the whole trial by a double click on the first row's time axis (on a curve, a
    # click names an event): the envelope again, in every row.
    point = page.evaluate(AT_TIME, [30.0, 0])
    axis = page.evaluate(
        "() => { const ya = document.querySelector('#plot-curves .curve-plot')._fullLayout.yaxis;"
        " return ya._length / 2 + 12; }"
    )
    page.mouse.dblclick(point["x"], point["y"] + axis)
    page.wait_for_function(
        "() => document.getElementById('plot-curves').dataset.window === '0-6000'"
    )
    assert page.evaluate(TRACES, "MCP2 flexion")["counts"] == whole["counts"]
    ranges = [r["range"] for r in page.evaluate(ROWS)]
    assert all(r == ranges[0] for r in ranges) and ranges[0][0] <= 0 and ranges[0][1] > 59.5
    assert page.errors == []


#: Page coordinates of time t (s) in the middle of row i's plot area.
AT_TIME = """([t, i]) => {
    const gd = document.querySelectorAll('#plot-curves .curve-plot')[i];
    const xa = gd._fullLayout.xaxis, ya = gd._fullLayout.yaxis;
    // The rows are taller than the window: bring row i into view.
    window.scrollTo(0, window.scrollY + gd.getBoundingClientRect().top + ya._offset - 80);
    const box = gd.getBoundingClientRect();
    return { x: box.left + xa._offset + xa.l2p(t), y: box.top + ya._offset + ya._length / 2 };
}"""


#: Keeps the time (s) of the sample Plotly last hovered in row i in ``window.hoveredAt``.
WATCH_HOVER = """(i) => {
    const gd = document.querySelectorAll('#plot-curves .curve-plot')[i];
    window.hoveredAt = null;
    if (!gd.dataset.hoverWatched) {
        gd.dataset.hoverWatched = 'true';
        gd.on('plotly_hover', (ev) => { window.hoveredAt = ev.points[0].x; });
    }
}"""
#: Whether the hovered sample of row i is within 2 pixels of time t.
HOVERED_NEAR = """([t, i]) => {
    const gd = document.querySelectorAll('#plot-curves .curve-plot')[i];
    const xa = gd._fullLayout.xaxis;
    return window.hoveredAt !== null && Math.abs(xa.l2p(window.hoveredAt) - xa.l2p(t)) <= 2;
}"""

#: The labels of the event lines drawn in each row, by group.
EVENT_LINES = """() => Object.fromEntries(Array.from(
    document.querySelectorAll('#plot-curves .curve-row'), (row) => [row.dataset.group,
        row.querySelector('.curve-plot').layout.shapes
            .filter((s) => s.label && s.label.text).map((s) => s.label.text).sort()]))"""


def _click_curve_at(page, t: float, row: int = 0) -> None:
    point = page.evaluate(AT_TIME, [t, row])
    page.evaluate(WATCH_HOVER, row)
    page.mouse.move(point["x"] - 5, point["y"])
    page.mouse.move(point["x"], point["y"])
    # Plotly reports a click on the points it hovers, and it throttles its hover events:
    # wait until the hover has caught up with the pointer (not the move before it).
    page.wait_for_function(HOVERED_NEAR, arg=[t, row])
    page.mouse.down()
    page.mouse.up()


def _lines_in_every_row(page, names: list[str]) -> None:
    groups = json.loads(page.get_attribute("#plot-curves", "data-groups"))
    lines = page.evaluate(EVENT_LINES)
    assert groups and lines == {group: sorted(names) for group in groups}, lines


def _api_events(page, base, trial) -> dict:
    response = page.request.get(base + f"/api/v1/trials/{trial.public_id}/events/")
    assert response.ok
    return response.json()["events"]


def test_events_set_by_clicking_a_curve_are_saved_drawn_and_removed(
    page, live_server, trial, log_in, people
):
    base = live_server.url
    _open(page, base, trial, log_in)
    rows = len(page.evaluate("() => JSON.parse(document.getElementById('plot-curves')"
                             ".dataset.groups)"))  # fmt: skip

    _click_curve_at(page, 12.0)
    page.wait_for_selector("#event-form:not([hidden])")
    frame = int(page.input_value("#event-frame"))
    # The point clicked is a sample of the envelope drawn: within one bucket of the
    # pointer's time (frame 1201 at 12 s; the capture's frames start at 1). The form's
    # frame field is there to place it exactly.
    bucket = int(page.get_attribute("#plot-curves", "data-bucket"))
    assert abs(frame - (1 + 1200)) <= bucket + 1, (frame, bucket)

    # A name that is no slug is refused before anything is sent.
    page.fill("#event-name", "Grasp onset!")
    page.click("#event-form button[type=submit]")
    page.wait_for_selector("#events-status.error")
    assert "short slug" in page.inner_text("#events-status")
    assert _api_events(page, base, trial) == {}

    page.fill("#event-name", "onset")
    page.click("#event-form button[type=submit]")
    page.wait_for_selector("#events[data-count='1']")
    assert _api_events(page, base, trial) == {"onset": frame}
    assert "frame " + str(frame) in page.inner_text("#events-list")
    _lines_in_every_row(page, ["onset"])

    # A second event, clicked in the last row, placed by editing the frame number.
    _click_curve_at(page, 40.0, row=rows - 1)
    page.wait_for_selector("#event-form:not([hidden])")
    assert abs(int(page.input_value("#event-frame")) - (1 + 4000)) <= bucket + 1
    page.fill("#event-name", "release")
    page.fill("#event-frame", "4321")
    page.click("#event-form button[type=submit]")
    page.wait_for_selector("#events[data-count='2']")
    assert _api_events(page, base, trial) == {"onset": frame, "release": 4321}
    _lines_in_every_row(page, ["onset", "release"])

    # A frame outside the capture (clicked in the third row): the API's message, nothing
    # changed.
    _click_curve_at(page, 30.0, row=2)
    page.fill("#event-name", "offset")
    page.fill("#event-frame", "7000")
    page.click("#event-form button[type=submit]")
    page.wait_for_selector("#events-status.error")
    assert "frames are 1 to 6000" in page.inner_text("#events-status")
    assert set(_api_events(page, base, trial)) == {"onset", "release"}

    page.click("#events-list li[data-event=onset] button")
    page.wait_for_selector("#events[data-count='1']")
    assert _api_events(page, base, trial) == {"release": 4321}
    _lines_in_every_row(page, ["release"])
    # Removed in the page as in the API, and still so after a reload: the rows drawn after
    # the events were shown draw them too.
    page.reload()
    page.wait_for_selector("#events[data-count='1']")
    page.wait_for_selector("#curves[data-all-drawn=true]")
    _lines_in_every_row(page, ["release"])
    assert [e for e in page.errors if "status of 422" not in e] == []


def test_a_reader_sees_the_events_but_no_controls(page, live_server, trial, log_in, people):
    _, alice, _ = people
    events.set_events(user=alice, trial=trial, events={"onset": 1500, "release": 4500})
    _open(page, live_server.url, trial, log_in, who="victor")
    page.wait_for_selector("#events[data-count='2']")
    _lines_in_every_row(page, ["onset", "release"])
    assert page.inner_text("#events-list").count("frame ") == 2
    assert page.locator("#event-form").count() == 0
    assert page.locator("#events-list button").count() == 0
    _click_curve_at(page, 12.0)  # a click on a curve offers nothing to edit
    assert page.locator("#event-form").count() == 0
    assert page.errors == []
