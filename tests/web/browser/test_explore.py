"""The Explore page in headless Chromium: a shared query draws its plots and counts, and the
download buttons give the same rows as the API."""

from __future__ import annotations

import io

import pandas as pd
import pyarrow.parquet as pq
import pytest

from tests.web.cohort.conftest import cohort  # noqa: F401  (the fixture)

pytestmark = [pytest.mark.browser, pytest.mark.integration]


def test_a_shared_query_draws_the_plots_and_downloads_its_rows(
    page,
    live_server,
    cohort,  # noqa: F811
    log_in,
    artifacts,
):
    base = live_server.url
    log_in(page, base, "alice-c")
    page.click("text=Explore")
    page.wait_for_url(base + "/explore/")
    query = "?sex=female&angle=mcp2_flexion&statistic=rom_robust&grouping=grasp_type"
    page.goto(base + "/explore/" + query)
    page.wait_for_function(
        "() => document.getElementById('explore-counts').textContent.includes('match')"
    )
    assert page.inner_text("#explore-counts") == "2 labs, 2 subjects, 4 trials match."
    page.wait_for_selector("#box-plot .boxlayer .trace")
    assert page.locator("#box-plot .boxlayer .trace").count() == 2  # one colour per lab
    page.wait_for_selector("#curve-plot .scatterlayer .trace")
    assert "4 trials" in page.inner_text("#curve-status")
    page.screenshot(path=str(artifacts / "explore.png"), full_page=True)

    with page.expect_download() as csv_download:
        page.click("#download-csv")
    frame = pd.read_csv(csv_download.value.path())
    assert sorted(frame["subject_code"]) == ["A1", "A1", "A1", "B1"]
    assert set(frame["angle"]) == {"mcp2_flexion"}
    with page.expect_download() as parquet_download:
        page.click("#download-parquet")
    with open(parquet_download.value.path(), "rb") as f:
        table = pq.read_table(io.BytesIO(f.read()))
    assert table.num_rows == 4

    page.select_option("select[name=sex]", "male")
    page.wait_for_function(
        "() => document.getElementById('explore-counts').textContent.startsWith('1 labs')"
    )
    assert "sex=male" in page.url  # the address holds the query to share
    assert page.errors == []
