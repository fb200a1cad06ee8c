"""``ujiweb_client.py export``, run as a user runs it, against a live server."""

from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pyarrow.parquet as pq
import pytest

from tests.web.cohort.conftest import cohort  # noqa: F401  (the fixture)
from ujiweb.api import services as tokens

from .conftest import ROOT

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]

SCRIPT = ROOT / "scripts" / "ujiweb_client.py"


def export(live_server, key, *args):
    return subprocess.run(
        [sys.executable, str(SCRIPT), "export", *args, "--url", live_server.url, "--token", key],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_client_exports_summaries_curves_and_event_values_to_files(
    live_server,
    cohort,  # noqa: F811
    tmp_path,
):
    _, key = tokens.create_token(user=cohort["alice"], name="export")
    out = tmp_path / "rom.parquet"
    done = export(
        live_server, key, "summaries", "sex=female", "angle=mcp2_flexion", "--out", str(out)
    )
    assert done.returncode == 0, done.stderr
    table = pq.read_table(out).to_pandas()
    assert sorted(table["subject_code"]) == ["A1", "A1", "A1", "B1"]
    assert not (tmp_path / "rom.parquet.part").exists()

    curves = tmp_path / "curves.csv"
    done = export(
        live_server, key, "curves", "angle=mcp2_flexion", "points=11", "start=onset",
        "--format", "csv", "--out", str(curves),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "6 trial(s) left out" in done.stdout  # none has an onset event
    assert pd.read_csv(curves).empty

    events = tmp_path / "events.csv"
    assert export(live_server, key, "event-values", "--out", str(events)).returncode == 0
    assert list(pd.read_csv(events).columns)[:2] == ["lab", "lab_id"]


def test_a_filter_the_server_does_not_know_is_reported(live_server, cohort, tmp_path):  # noqa: F811
    _, key = tokens.create_token(user=cohort["alice"], name="export")
    done = export(live_server, key, "summaries", "shoe_size=44", "--out", str(tmp_path / "x.csv"))
    assert done.returncode == 1
    assert "unknown query parameter 'shoe_size'" in done.stderr
    assert not (tmp_path / "x.csv").exists()
