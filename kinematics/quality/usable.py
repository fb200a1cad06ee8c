"""Whether a capture holds data the model can use at all, before any other check.

A file can be well formed and still hold nothing to compute: a header and no data row, every
marker cell empty, every marker at one point, coordinates no lab can measure (``1e308``,
``inf``), a frame rate that is not a rate, millimetre values labelled as metres (a hand a
thousand times too large). (Ref2 the same capture as Ref1 is a finding of
:mod:`kinematics.quality.refcheck`.) Each is refused here with a message naming the file, and the
same functions run at the upload check and in the worker, so what the one lets through the
other computes.

Bounds, each with its reason:

- a coordinate within :data:`MAX_COORDINATE_MM` (10 km) of the lab origin: every capture
  volume is far smaller, and the writers print every value with 4 decimals in 16 digits;
  a hand in millimetres labelled as metres stays below it and is named by its span;
- a model output (an angle, a moment) within :data:`MAX_COORDINATE_MM` in its own unit;
- a frame rate above 0 and at most :data:`MAX_RATE_HZ` (100 kHz);
- the hand markers of one frame spanning :data:`HAND_SPAN_MM` (30 to 500 mm): the largest
  distance between two markers of an adult hand, wrist to fingertip, is about 180 to 230 mm,
  a child's about 120 mm, and any length unit mistaken for another is a factor of 10 or
  more off.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from kinematics.capture import Capture, Channel
from kinematics.gaps import any_missing
from kinematics.markers import REQUIRED

MAX_COORDINATE_MM = 1.0e7
MAX_RATE_HZ = 1.0e5
HAND_SPAN_MM = (30.0, 500.0)
#: Markers closer than this (mm) to their frame's centre in every frame are "at one point".
ONE_POINT_MM = 0.001  # 1 micrometre: a hand in metres read as millimetres still spans 0.2 mm


def capture_problems(capture: Capture) -> list[str]:
    """Why ``capture`` holds no usable data, one sentence per problem (empty when it does)."""
    source = capture.source
    rate = capture.rate_hz
    out: list[str] = []
    if not (np.isfinite(rate) and 0 < rate <= MAX_RATE_HZ):
        out.append(
            f"{source}: the frame rate is {rate:g} Hz; expected a rate above 0 and up to "
            f"{MAX_RATE_HZ:,.0f} Hz. Re-export the trial with its capture rate."
        )
    if capture.n_frames == 0:
        out.append(
            f"{source}: the file holds no data rows after its header; expected at least one "
            "frame of marker positions. Re-export the trial with its frames."
        )
        return out
    if not capture.markers:
        out.append(
            f"{source}: holds no marker trajectories (no Trajectories section, or one without "
            f"labels); expected the {len(REQUIRED)} hand markers {', '.join(REQUIRED)} (the "
            "wrist markers with R or L in front, e.g. RWRA). Export the trial with its "
            "trajectories."
        )
        return out
    channels = (*capture.markers, *capture.model_outputs)
    for ch in () if _all_within_bound(channels) else channels:
        problem = _value_problem(source, capture, ch.label, ch.values, ch.units)
        if problem:
            out.append(problem)
            break  # one is enough to say the file is wrong
    if out:
        return out
    if capture.markers and all(np.isnan(ch.values).all() for ch in capture.markers):
        out.append(
            f"{source}: holds no marker sample: every marker cell of its {capture.n_frames:,} "
            f"frames is empty; expected the trajectories of the hand markers "
            f"({len(capture.markers)} markers are labelled). Re-export the trial after "
            "labelling it."
        )
    elif one_point(capture):
        out.append(
            f"{source}: every marker is at the same point in every frame; expected the markers "
            "spread over the hand. Re-export the trial from the labelled trajectories."
        )
    return out


def _value_problem(
    source: str, capture: Capture, label: str, values: np.ndarray, units: str
) -> str | None:
    finite = np.isfinite(values) | np.isnan(values)
    too_far = np.abs(np.where(finite, values, 0.0)) > MAX_COORDINATE_MM
    bad = ~finite | too_far
    if not bad.any():
        return None
    row, col = (int(i[0]) for i in np.nonzero(bad))
    value = float(values[row, col])
    frame = int(capture.frames[row])
    what = "XYZ"[col] if values.shape[1] == 3 else f"component {col + 1}"
    unit = units or "(no unit)"
    return (
        f"{source}: {label} {what} at frame {frame} (data row {row + 1}) is {value:g} {unit}; "
        f"expected a finite value within {MAX_COORDINATE_MM:,.0f} {unit} of zero, or an empty "
        "cell for a missing sample"
    )


def _all_within_bound(channels: tuple[Channel, ...]) -> bool:
    """Whether no value of ``channels`` but NaN is beyond :data:`MAX_COORDINATE_MM`: the quick
    answer for a well-formed file, which :func:`_value_problem` then need not search.

    A reader's channels are column views of one table: that table is reduced once, in
    memory order, instead of every channel's strided columns. A table holds more than its
    channels (the frame numbers, say), so ``False`` only means "not shown".
    """
    arrays: dict[int, np.ndarray] = {}
    for ch in channels:
        whole = ch.values.base
        if not isinstance(whole, np.ndarray) or whole.dtype != ch.values.dtype:
            whole = ch.values
        arrays[id(whole)] = whole
    # fmin and fmax skip NaN; an array of nothing but NaN reduces to NaN and is not shown.
    return all(
        a.size == 0
        or (
            -MAX_COORDINATE_MM <= np.fmin.reduce(a, axis=None)
            and np.fmax.reduce(a, axis=None) <= MAX_COORDINATE_MM
        )
        for a in arrays.values()
    )


def one_point(capture: Capture) -> bool:
    """Whether two or more markers are present and all coincide in every frame they share."""
    if len(capture.markers) < 2 or _two_markers_apart(capture):
        return False
    stack = np.stack([ch.values for ch in capture.markers], axis=1)  # (n_frames, n_markers, 3)
    present = ~np.isnan(stack).any(axis=2)
    frames = present.sum(axis=1) >= 2
    if len(capture.markers) < 2 or not frames.any():
        return False
    shared = stack[frames]
    centre = np.nanmean(shared, axis=1, keepdims=True)
    spread = np.linalg.norm(shared - centre, axis=2)
    return bool(np.nanmax(spread) < ONE_POINT_MM)


def _two_markers_apart(capture: Capture) -> bool:
    """Whether the first marker and another one, both present in a frame, are farther apart
    there than :func:`one_point` allows: the quick answer for every real capture.

    Two markers ``d`` apart are not both within ``d / 2`` of any centre (the triangle
    inequality), so the frame's largest distance to the centre is at least ``d / 2``; twice
    the margin keeps rounding out of it. ``False`` only means "not shown": the full test runs.
    """
    first = capture.markers[0].values
    for ch in capture.markers[1:]:
        apart = np.linalg.norm(first - ch.values, axis=1)  # NaN where either is missing
        if np.fmax.reduce(apart, initial=0.0) > 4 * ONE_POINT_MM:
            return True
    return False


def hand_span_problem(source: str, points: Mapping[str, np.ndarray], units: str) -> str | None:
    """The hand markers' span against :data:`HAND_SPAN_MM` (a wrong length unit), or None.

    ``points`` are the canonical hand markers (mm, each (n_frames, 3)); the span is the
    median over frames of the largest distance between two of them.
    """
    names = sorted(points)
    if len(names) < 2:
        return None
    missing = any_missing([points[n] for n in names], len(points[names[0]]))
    usable = np.flatnonzero(~missing)
    if not usable.size:
        return None
    every = usable[:: max(1, usable.size // 200)]  # 200 frames say it as well
    rows = np.stack([points[n][every] for n in names], axis=1)
    # Each pair once, itself included (the distance from b to a is the one from a to b, bit
    # for bit; a marker's own distance is 0, or NaN with an infinite coordinate, as in the
    # whole matrix of pairs).
    a, b = np.triu_indices(len(names))
    gaps = np.linalg.norm(rows[:, a] - rows[:, b], axis=-1)
    span = float(np.median(gaps.max(axis=1)))
    low, high = HAND_SPAN_MM
    if low <= span <= high:
        return None
    guess = (
        " Were millimetre values labelled as metres (or centimetres)?"
        if span > high
        else " Were metre values labelled as millimetres?"
    )
    return (
        f"{source}: the hand markers span {span:,.1f} mm after converting the file's units "
        f"({units or 'mm'}) to millimetres; a hand spans {low:g} to {high:g} mm.{guess} "
        "Re-export the trial with the units of its values."
    )
