"""Each result stores its whole-capture curves (101 instants per angle) when its run
finishes; they equal numpy.interp on the stored series, cohort curves read them, results
stored before get theirs on first use, and curves between events still come from the
series."""

from __future__ import annotations

import numpy as np
import pytest
from django.http import QueryDict

from tests.web.cohort.conftest import stored_series
from ujiweb.cohort import curves as cohort_curves
from ujiweb.cohort import filters
from ujiweb.processing import curves, formats
from ujiweb.processing.models import ResultCurve, TrialResult

pytestmark = pytest.mark.django_db


def series_of(result: TrialResult) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    with result.angles.file.open("rb") as f:
        return formats.read_angle_values(f.read())


def stored_curves(result: TrialResult) -> dict[str, np.ndarray]:
    return {
        c.angle: np.frombuffer(c.values, dtype="<f8")
        for c in ResultCurve.objects.filter(trial_result=result)
    }


def test_a_finished_run_stores_every_angles_curve_equal_to_numpy_interp(cohort):
    result = TrialResult.objects.order_by("pk").first()
    assert result.curve_points == curves.POINTS == 101
    names, frames, table = series_of(result)
    found = stored_curves(result)
    assert sorted(found) == sorted(names)
    at = np.linspace(frames[0], frames[-1], 101)
    for j, name in enumerate(names):
        want = np.interp(at, frames, table[:, j])
        got = found[name]
        assert np.array_equal(np.isnan(got), np.isnan(want)), name
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=name)
        assert got[0] == table[0, j] or np.isnan(table[0, j])


def api_curves(api, **query) -> dict[str, list[float | None]]:
    """trial id -> the values of one angle's curve, from the JSON pages."""
    rows = api.get("/api/v1/curves/", {"page_size": 1000, **query}).json()["results"]
    out: dict[str, list] = {}
    for r in rows:
        out.setdefault(r["trial_id"], []).append(r["value"])
    return out


def as_array(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values])


def test_cohort_curves_over_whole_captures_read_the_stored_curves(cohort):
    api = cohort["api"]["alice"]
    # A stored curve altered on purpose: the request shows it, so it read the stored rows.
    result = TrialResult.objects.order_by("pk").first()
    row = ResultCurve.objects.get(trial_result=result, angle="mcp2_flexion")
    altered = np.frombuffer(row.values, dtype="<f8") + 1.0
    row.values = altered.tobytes()
    row.save()
    got = api_curves(api, angle="mcp2_flexion")
    assert np.array_equal(as_array(got[str(result.trial.public_id)]), altered, equal_nan=True)
    # 21 instants are not stored: computed from the series.
    names, frames, table = series_of(result)
    want = np.interp(
        np.linspace(frames[0], frames[-1], 21), frames, table[:, names.index("mcp2_flexion")]
    )
    got21 = as_array(api_curves(api, angle="mcp2_flexion", points=21)[str(result.trial.public_id)])
    np.testing.assert_allclose(got21, want, atol=1e-9)


def test_stored_curves_equal_those_computed_from_the_archives(cohort):
    f = filters.parse(QueryDict("angle=mcp2_flexion,cmc1_abduction,pip5_flexion"))
    plan = cohort_curves.plan(cohort["alice"], f, start=None, end=None, points=101)
    assert plan.rows
    from_rows = cohort_curves.curves_of(plan, plan.rows)
    for row, got in zip(plan.rows, from_rows, strict=True):
        want = cohort_curves.trial_curves(row, plan.angles, 101)
        assert np.array_equal(got, want, equal_nan=True)


def test_results_stored_before_curves_get_theirs_on_first_use(cohort):
    api = cohort["api"]["alice"]
    before = api_curves(api, angle="pip2_flexion,cmc1_flexion")
    ResultCurve.objects.all().delete()
    TrialResult.objects.update(curve_points=None)
    after = api_curves(api, angle="pip2_flexion,cmc1_flexion")
    assert after.keys() == before.keys()
    for trial, values in before.items():
        assert np.array_equal(as_array(after[trial]), as_array(values), equal_nan=True)
    asked = TrialResult.objects.filter(trial__public_id__in=list(after))
    assert {r.curve_points for r in asked} == {101}
    result = asked.first()
    names, _, _ = series_of(result)
    assert sorted(stored_curves(result)) == sorted(names)


def test_curves_between_events_at_101_instants_come_from_the_series(cohort):
    api = cohort["api"]["alice"]
    trial = cohort["sessions"][0].trials.first()
    first = trial.file.parse_summary["first_frame"]
    onset, offset = first + 15, first + 95
    api.put(
        f"/api/v1/trials/{trial.public_id}/events/",
        {"events": {"onset": onset, "offset": offset}},
        format="json",
    )
    got = api_curves(api, angle="pip2_flexion", start="onset", end="offset")
    result = trial.results.get()
    series = stored_series(result, "pip2_flexion")
    _, frames, _ = series_of(result)
    want = np.interp(np.linspace(onset, offset, 101), frames, series)
    np.testing.assert_allclose(as_array(got[str(trial.public_id)]), want, atol=1e-9)
