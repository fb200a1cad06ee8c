"""The trial page in headless Chromium: the curves keep their height, the page fits a phone.

A processed simulated session with two repetitions of one task is opened as its contributor.
Screenshots go to ``test-artifacts/browser/``.
"""

from __future__ import annotations

import pytest
from django.urls import reverse

from ujiweb.labs.models import Role
from ujiweb.processing.tasks import process_run
from ujiweb.studies.services import TrialUpload

pytestmark = [pytest.mark.browser, pytest.mark.integration]

#: Pixel height of each group's plot area (the y axis of its row), by row.
ROW_HEIGHTS = """() => {
    const full = document.getElementById('plot-curves')._fullLayout;
    return Object.keys(full).filter((k) => /^yaxis\\d*$/.test(k)).sort()
        .map((k) => Math.round(full[k]._length));
}"""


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
    """Resize the window and wait until Plotly has resized the curves to it (it does so a
    moment after the window's resize event, and says so with a relayout event)."""
    page.evaluate(
        """() => { window.relayouts = 0;
                   document.getElementById('plot-curves')
                       .on('plotly_relayout', () => { window.relayouts += 1; }); }"""
    )
    page.set_viewport_size(size)
    page.wait_for_function("() => window.relayouts > 0")


def _open_trial(page, base, session, log_in) -> None:
    log_in(page, base, "alice")
    trial = session.trials.get(position=0)
    page.goto(base + reverse("web:trial", args=[trial.public_id]))
    page.wait_for_selector("#curves[data-ready=true]")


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
    for size in ({"width": 1000, "height": 800}, {"width": 1280, "height": 900}):
        _resize(page, size)
    page.screenshot(path=str(artifacts / "after-resize.png"), full_page=True)

    assert page.evaluate(ROW_HEIGHTS) == before
    assert page.locator("#plot-curves").bounding_box()["height"] == figure_height
    # The 3D view stays where the reader scrolled to: nothing above it changed height.
    assert page.evaluate("() => window.scrollY") == scroll_after_3d
    assert page.errors == []
