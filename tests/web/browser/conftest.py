"""Fixtures of the browser tests: Debian's Chromium through Playwright, against the live server.

The browser is the system's ``/usr/bin/chromium`` (``CHROMIUM_PATH`` overrides it); the tests
never download a browser. Screenshots and downloads go to ``test-artifacts/browser/<test>/``
(ignored by git) so that a failed run can be looked at.
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import numpy as np
import pytest

# Playwright's sync API runs an event loop in the test's thread; Django's ORM refuses to run
# under a running loop unless told that this thread is not serving async code.
os.environ.setdefault("DJANGO_ALLOW_ASYNC_UNSAFE", "true")

ROOT = Path(__file__).resolve().parents[3]
ARTIFACTS = ROOT / "test-artifacts" / "browser"
CHROMIUM = os.environ.get("CHROMIUM_PATH", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
PASSWORD = "pw-for-tests-only"  # the tests/web/conftest.py factories' password


@pytest.fixture(scope="session")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"the browser tests need Chromium at {CHROMIUM} (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


@pytest.fixture
def artifacts(request) -> Path:
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name)
    path = ARTIFACTS / name
    path.mkdir(parents=True, exist_ok=True)
    return path


class PageErrors(list):
    """Uncaught script errors and failed requests of a page, checked at the end of a test."""


@pytest.fixture
def page(browser, artifacts):
    context = browser.new_context(accept_downloads=True, viewport={"width": 1280, "height": 900})
    context.set_default_timeout(20_000)
    pg = context.new_page()
    errors = PageErrors()
    pg.on("pageerror", lambda exc: errors.append(f"script error: {exc}"))
    pg.on(
        "console",
        lambda msg: errors.append(f"console: {msg.text}") if msg.type == "error" else None,
    )
    pg.errors = errors
    yield pg
    try:
        pg.screenshot(path=str(artifacts / "last.png"), full_page=True)
    finally:
        context.close()


@pytest.fixture
def log_in():
    """Log in through the login form; ends on the dashboard."""

    def do(page, base_url: str, username: str, password: str = PASSWORD) -> None:
        page.goto(base_url + "/")
        page.fill("input[name=username]", username)
        page.fill("input[name=password]", password)
        page.click("button[type=submit]")
        page.wait_for_url(base_url + "/")

    return do


GAP = slice(100, 106)  # rows of FT2 missing in the task of ``gap_task``


@pytest.fixture(scope="session")
def gap_task(tmp_path_factory) -> Path:
    """The task of the shared simulated session (seed 11) with a 6-frame gap in FT2."""
    from kinematics import simulate
    from kinematics.io.vicon_csv import write_vicon_csv

    sim = simulate.simulate_session(seed=11, duration_s=3.0)

    def with_gap(ch):
        if ch.name != "FT2":
            return ch
        values = ch.values.copy()
        values[GAP] = np.nan
        return dataclasses.replace(ch, values=values)

    path = tmp_path_factory.mktemp("gap") / "grasp_gap.csv"
    write_vicon_csv(
        path, dataclasses.replace(sim.task, markers=tuple(map(with_gap, sim.task.markers)))
    )
    return path
