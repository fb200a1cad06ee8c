"""Captures with nothing to compute are refused by name, at the check and in processing alike."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kinematics import pipeline
from kinematics.errors import KinematicsInputError
from kinematics.io.trc import parse_trc
from kinematics.io.vicon_csv import parse_vicon_csv
from kinematics.options import ProcessOptions
from kinematics.quality.usable import capture_problems, hand_span_problem, one_point
from kinematics.simulate import simulate_session
from tests import hostile_corpus as corpus


@pytest.fixture(scope="module")
def sim():
    return simulate_session(seed=21, duration_s=1.0)


@pytest.fixture(scope="module")
def good():
    return corpus.good_session(seed=21)


def with_values(capture, change):
    markers = tuple(
        dataclasses.replace(ch, values=change(i, ch.values.copy()))
        for i, ch in enumerate(capture.markers)
    )
    return dataclasses.replace(capture, markers=markers, source="bad.csv")


def refused_both_ways(sim, task) -> str:
    """The check's message for ``task``, which processing refuses with the same words."""
    found = pipeline.check_session(sim.ref1, sim.ref2, [task], ProcessOptions())
    assert [p.source for p in found] == [task.source]
    with pytest.raises(KinematicsInputError) as raised:
        pipeline.process_session(sim.ref1, sim.ref2, [task], ProcessOptions())
    assert str(raised.value) == found[0].message
    return found[0].message


def test_a_good_capture_has_no_problem(sim):
    assert capture_problems(sim.ref1) == capture_problems(sim.task) == []


def test_a_capture_without_frames_is_refused_by_the_check_and_by_processing(sim):
    empty = dataclasses.replace(
        with_values(sim.task, lambda _i, v: v[:0]), frames=sim.task.frames[:0], model_outputs=()
    )
    assert refused_both_ways(sim, empty) == (
        "bad.csv: the file holds no data rows after its header; expected at least one frame of "
        "marker positions. Re-export the trial with its frames."
    )


def test_a_capture_with_every_marker_cell_empty_is_refused(sim):
    message = refused_both_ways(sim, with_values(sim.task, lambda _i, v: v * np.nan))
    assert message.startswith(f"bad.csv: holds no marker sample: every marker cell of its {100}")


def test_every_marker_at_one_point_is_refused(sim):
    message = refused_both_ways(sim, with_values(sim.task, lambda _i, v: v * 0 + 5.0))
    assert "every marker is at the same point in every frame" in message


@pytest.mark.parametrize("value", [np.inf, -np.inf, 1e308, -2e7])
def test_an_infinite_or_absurd_coordinate_is_named_with_marker_and_frame(sim, value):
    def change(i, v):
        if i == 3:
            v[7, 1] = value
        return v

    message = refused_both_ways(sim, with_values(sim.task, change))
    label = sim.task.markers[3].label
    frame = int(sim.task.frames[7])
    assert message.startswith(f"bad.csv: {label} Y at frame {frame} (data row 8) is {value:g} mm")


@pytest.mark.parametrize("rate", [0.0, -100.0, np.nan, np.inf, 1e6])
def test_a_frame_rate_that_is_not_one_is_refused(sim, rate):
    bad = dataclasses.replace(sim.task, rate_hz=rate, source="bad.csv")
    assert capture_problems(bad)[0].startswith(f"bad.csv: the frame rate is {rate:g} Hz")


@pytest.mark.parametrize(("factor", "hint"), [(1000.0, "labelled as metres"), (0.001, "metre")])
def test_a_hand_a_thousand_times_too_large_or_small_names_the_units(sim, factor, hint):
    task = with_values(sim.task, lambda _i, v: v * factor)
    task = dataclasses.replace(task, units="m")
    message = refused_both_ways(sim, task)
    assert message.startswith("bad.csv: the hand markers span") and hint in message


def test_the_hand_span_of_the_simulated_hand_is_plausible(sim):
    from kinematics.markers import map_markers

    points = map_markers(sim.ref1, side="right").points
    assert hand_span_problem("ref1.csv", points, "mm") is None


def test_a_capture_without_any_marker_says_which_markers_are_expected(sim):
    bare = dataclasses.replace(sim.task, markers=(), source="bad.csv")
    [message] = capture_problems(bare)
    assert message.startswith("bad.csv: holds no marker trajectories")
    assert "WRA" in message and "FT5" in message


def test_a_low_pass_cutoff_above_half_the_rate_is_refused_before_processing(sim):
    options = ProcessOptions(lowpass_hz=60.0)
    [problem] = pipeline.check_session(sim.ref1, sim.ref2, [sim.task], options)
    assert problem.source == "options" and "below 50 Hz" in problem.message
    with pytest.raises(KinematicsInputError, match="below 50 Hz"):
        pipeline.process_session(sim.ref1, sim.ref2, [sim.task], options)


def test_a_trc_whose_header_contradicts_its_data_is_refused_naming_line_3(good):
    frames = corpus.as_trc(good.task, frames=2 * good.n_frames)
    with pytest.raises(KinematicsInputError) as raised:
        parse_trc(frames, "frames.trc")
    assert str(raised.value).startswith(
        f"frames.trc, line 3: the header declares NumFrames {2 * good.n_frames} but the file "
        f"holds {good.n_frames} data rows"
    )
    with pytest.raises(KinematicsInputError, match="line 3: the header declares NumMarkers 7 but"):
        parse_trc(corpus.as_trc(good.task, markers=7), "markers.trc")
    assert parse_trc(corpus.as_trc(good.task), "good.trc").n_frames == good.n_frames


def test_a_trc_with_headers_and_no_rows_is_refused(good):
    with pytest.raises(KinematicsInputError, match=r"rows.trc, line \d+: the file holds no data"):
        parse_trc(corpus.trc_without_rows(good.task), "rows.trc")


def test_a_utf16_export_is_named_and_the_way_to_re_export_said(good):
    text = b"\xff\xfe" + good.task.decode().encode("utf-16-le")
    for raw in (text, text[2:]):  # with its byte-order mark and without
        with pytest.raises(KinematicsInputError) as raised:
            parse_vicon_csv(raw, "utf16.csv")
        assert str(raised.value).startswith("utf16.csv, line 1: the file is UTF-16 text")
        assert "UTF-8" in str(raised.value)


def test_cr_only_line_ends_are_read_like_crlf(good):
    cr = parse_vicon_csv(good.task.replace(b"\r\n", b"\r"), "cr.csv")
    crlf = parse_vicon_csv(good.task, "crlf.csv")
    assert cr.n_frames == crlf.n_frames
    for a, b in zip(cr.markers, crlf.markers, strict=True):
        np.testing.assert_array_equal(a.values, b.values)


# --- The quick paths held to plain statements of the same rules -----------------------------
# capture_problems reduces a reader's whole table once, one_point first looks for two markers
# apart and hand_span_problem stacks only the frames it measures; each must answer as these
# plain versions (written as the checks were before those shortcuts) do.

MAX_MM = 1.0e7


def plain_value_problem(capture) -> str | None:
    """The first channel value neither NaN nor within 10 km of zero, as capture_problems
    words it."""
    for ch in (*capture.markers, *capture.model_outputs):
        bad = ~np.isnan(ch.values) & ~(np.abs(ch.values) <= MAX_MM)
        if bad.any():
            row, col = (int(i[0]) for i in np.nonzero(bad))
            what = "XYZ"[col] if ch.values.shape[1] == 3 else f"component {col + 1}"
            return (
                f"{capture.source}: {ch.label} {what} at frame {int(capture.frames[row])} "
                f"(data row {row + 1}) is {float(ch.values[row, col]):g} {ch.units or '(no unit)'}"
            )
    return None


def plain_one_point(capture) -> bool:
    stack = np.stack([ch.values for ch in capture.markers], axis=1)
    frames = (~np.isnan(stack).any(axis=2)).sum(axis=1) >= 2
    if len(capture.markers) < 2 or not frames.any():
        return False
    shared = stack[frames]
    spread = np.linalg.norm(shared - np.nanmean(shared, axis=1, keepdims=True), axis=2)
    return bool(np.nanmax(spread) < 0.001)


def plain_hand_span(points) -> float | None:
    stack = np.stack([points[n] for n in sorted(points)], axis=1)
    usable = ~np.isnan(stack).any(axis=2).any(axis=1)
    if not usable.any():
        return None
    rows = stack[usable][:: max(1, int(usable.sum()) // 200)]
    gaps = np.linalg.norm(rows[:, :, None, :] - rows[:, None, :, :], axis=-1)
    return float(np.median(gaps.max(axis=(1, 2))))


def one_table(capture, table: np.ndarray):
    """``capture`` with its markers as column views of ``table``, as a reader returns them."""
    markers = tuple(
        dataclasses.replace(ch, values=table[:, 3 * i : 3 * i + 3])
        for i, ch in enumerate(capture.markers)
    )
    return dataclasses.replace(capture, markers=markers, source="bad.csv")


def table_of(capture) -> np.ndarray:
    return np.concatenate([ch.values for ch in capture.markers], axis=1)


@pytest.mark.parametrize(
    "where",
    [
        None,
        (5, 7, np.inf),
        (70, 2, -np.inf),
        (33, 40, 2e7),
        (0, 0, -1.0000001e7),
        (99, 11, 1e7),  # on the bound: allowed
    ],
)
def test_a_coordinate_check_on_the_whole_table_names_what_the_plain_check_names(sim, where):
    table = table_of(sim.task)
    table[::9, 4] = np.nan  # missing samples are never a problem
    if where is not None:
        row, col, value = where
        table[row, col] = value
    task = one_table(sim.task, table)
    expected = plain_value_problem(task)
    found = capture_problems(task)
    if expected is None:
        assert found == []
    else:
        assert len(found) == 1 and found[0].startswith(expected + "; expected a finite value")


def test_a_table_column_beyond_the_bound_that_is_no_channel_refuses_nothing(sim):
    # Frame numbers past 10 km in the table the channels are views of: not a coordinate.
    table = np.concatenate([np.full((sim.task.n_frames, 1), 5e7), table_of(sim.task)], axis=1)
    task = one_table(sim.task, table[:, 1:])
    assert task.markers[0].values.base is not None
    assert plain_value_problem(task) is None
    assert capture_problems(task) == []


def test_a_model_output_beyond_the_bound_is_found_in_its_own_array(sim):
    out = dataclasses.replace(sim.task.markers[0], label="SIM01:RElbowAngles", units="deg")
    values = np.zeros((sim.task.n_frames, 3))
    values[12, 1] = 3e7
    task = dataclasses.replace(
        sim.task, model_outputs=(dataclasses.replace(out, values=values),), source="bad.csv"
    )
    [message] = capture_problems(task)
    assert message.startswith(plain_value_problem(task))
    assert "SIM01:RElbowAngles Y at frame" in message and "3e+07 deg" in message


def _jittered(sim, micrometres: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    centre = np.array([10.0, -4.0, 250.0])

    def change(_i, v):
        return centre + rng.normal(scale=micrometres * 1e-3 / 3, size=v.shape)

    return with_values(sim.task, change)


@pytest.mark.parametrize(
    "capture",
    [
        "good",
        "one point",
        "jitter 0.2 um",
        "jitter 2 um",
        "first marker empty",
        "half the cells missing",
        "apart in one frame only",
        "one marker",
    ],
)
def test_one_point_answers_as_the_plain_check(sim, capture):
    rng = np.random.default_rng(3)
    task = {
        "good": sim.task,
        "one point": with_values(sim.task, lambda _i, v: v * 0 + 5.0),
        "jitter 0.2 um": _jittered(sim, 0.2),
        "jitter 2 um": _jittered(sim, 2.0),
        "first marker empty": with_values(
            _jittered(sim, 0.2), lambda i, v: v * np.nan if i == 0 else v
        ),
        "half the cells missing": with_values(
            sim.task, lambda _i, v: np.where(rng.random(v.shape) < 0.5, np.nan, v * 0 + 1.0)
        ),
        "apart in one frame only": with_values(
            sim.task,
            lambda i, v: np.where((np.arange(len(v)) == 50)[:, None] & (i == 2), 0.01, 0.0),
        ),
        "one marker": dataclasses.replace(sim.task, markers=sim.task.markers[:1]),
    }[capture]
    assert one_point(task) == plain_one_point(task)


def test_the_plain_and_quick_one_point_see_the_fixtures_both_ways(sim):
    # The cases above include both answers, so the comparison can fail either way.
    assert plain_one_point(_jittered(sim, 0.2)) and not plain_one_point(_jittered(sim, 2.0))


@pytest.mark.parametrize("scale", [1.0, 1000.0, 0.001])
@pytest.mark.parametrize("missing", [0.0, 0.1, 0.9])
def test_the_hand_span_is_measured_on_the_frames_the_plain_check_measures(sim, scale, missing):
    from kinematics.markers import map_markers

    # 1,200 frames, each marker a few millimetres off from frame to frame, so that measuring
    # other frames than the plain check gives another span.
    rng = np.random.default_rng(int(100 * missing))
    points = {}
    for n, p in map_markers(sim.task, side="right").points.items():
        moved = np.tile(p, (12, 1)) + rng.normal(scale=3.0, size=(12 * len(p), 3))
        points[n] = np.where(rng.random((len(moved), 1)) < missing / 10, np.nan, moved * scale)
    span = plain_hand_span(points)
    message = hand_span_problem("t.csv", points, "mm")
    assert span is not None
    if 30.0 <= span <= 500.0:
        assert message is None
    else:
        assert message is not None and message.startswith(
            f"t.csv: the hand markers span {span:,.1f} mm"
        )
