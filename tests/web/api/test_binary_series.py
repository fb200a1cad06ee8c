"""A trial's angle series as Arrow IPC and Parquet: the CSV's columns, typed, with exactly the
numbers the JSON and CSV print, readable by pandas and pyarrow in one line (the README's)."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ujiweb.api import services as tokens
from ujiweb.processing.tasks import process_run

pytestmark = pytest.mark.django_db

READERS = {
    "arrow": lambda body: pa.ipc.open_file(pa.BufferReader(body)).read_all(),
    "parquet": lambda body: pq.read_table(io.BytesIO(body)),
}
TYPES = {"arrow": "application/vnd.apache.arrow.file", "parquet": "application/vnd.apache.parquet"}


@pytest.fixture
def trial(processed):
    return processed.trials.get()


def as_float(text: str | None) -> float:
    return np.nan if text in (None, "") else float(text)


@pytest.mark.parametrize("fmt", ["arrow", "parquet"])
def test_the_binary_series_holds_the_numbers_the_json_and_csv_print(api, trial, fmt):
    url = f"/api/v1/trials/{trial.public_id}/angles/"
    response = api.get(url, {"format": fmt})
    assert response.status_code == 200
    assert response["Content-Type"] == TYPES[fmt]
    assert response["Content-Disposition"].endswith(f'_angles.{fmt}"')
    assert "Content-Encoding" not in response  # sent as it is
    table = READERS[fmt](response.getvalue())  # a stored file, streamed

    # Parse the JSON without turning its numbers into floats first: the float64 nearest
    # to the printed decimal is what the binary form must hold.
    text = json.loads(api.get(url).getvalue(), parse_float=str, parse_int=str)
    rows = list(csv.reader(io.StringIO(api.get(url, {"format": "csv"}).getvalue().decode())))
    assert table.column_names == rows[0]
    assert table.num_rows == len(rows) - 1 == int(text["n_frames"])
    assert table.schema.field("frame").type == pa.int32()
    assert table.schema.field("quality_flag").type == pa.uint8()
    assert table.column("frame").to_pylist() == [int(f) for f in text["frames"]]
    np.testing.assert_array_equal(table.column("time").to_numpy(), [float(t) for t in text["time"]])
    for name, series in text["angles"].items():
        column = table.column(name)
        assert column.type == pa.float64()
        printed = np.array([as_float(v) for v in series["values"]])
        got = column.to_numpy(zero_copy_only=False)
        np.testing.assert_array_equal(got, printed, err_msg=name)  # exactly, NaN as NaN
        assert column.null_count == int(np.isnan(printed).sum())
        assert table.column(f"{name}_filled").to_pylist() == series["filled"]
    for j, name in enumerate(rows[0]):
        if name in text["angles"]:
            from_csv = np.array([as_float(r[j]) for r in rows[1:]])
            np.testing.assert_array_equal(
                table.column(name).to_numpy(zero_copy_only=False), from_csv
            )
    meta = json.loads(table.schema.metadata[b"ujihand"])
    assert meta["trial"] == str(trial.public_id) and meta["rate_hz"] == float(text["rate_hz"])
    assert "degrees" in meta["units"]["angles"]


def test_chosen_angles_come_alone_in_the_binary_form(api, trial):
    url = f"/api/v1/trials/{trial.public_id}/angles/"
    body = api.get(url, {"format": "arrow", "angles": "pip2_flexion,mcp2_flexion"}).content
    names = READERS["arrow"](body).column_names
    assert names == ["frame", "time", "pip2_flexion", "mcp2_flexion", "pip2_flexion_filled",
                     "mcp2_flexion_filled", "quality_flag"]  # fmt: skip


def test_the_schema_offers_every_format(api):
    schema = api.get("/api/schema/", HTTP_ACCEPT="application/vnd.oai.openapi+json").json()
    operation = schema["paths"]["/api/v1/trials/{id}/angles/"]["get"]
    [fmt] = [p for p in operation["parameters"] if p["name"] == "format"]
    assert set(fmt["schema"]["enum"]) == {"json", "csv", "arrow", "parquet"}
    assert set(TYPES.values()) <= set(operation["responses"]["200"]["content"])


@pytest.mark.integration
def test_pandas_reads_the_series_from_the_server_in_one_line(
    live_server, user, lab, submit, sent, transactional_db
):
    session = submit(user, lab)
    process_run.apply(args=[sent[-1]])
    trial = session.trials.get()
    _, key = tokens.create_token(user=user, name="pandas")
    url = f"{live_server.url}/api/v1/trials/{trial.public_id}/angles/"
    auth = {"Authorization": f"Token {key}"}

    frame = pd.read_parquet(url + "?format=parquet", storage_options=auth)
    feather = pd.read_feather(url + "?format=arrow", storage_options=auth)

    pd.testing.assert_frame_equal(frame, feather)
    assert len(frame) == trial.results.get().n_frames
    assert frame["mcp2_flexion"].dtype == np.float64 and frame["frame"].dtype == np.int32
