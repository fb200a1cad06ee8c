"""Gap filling and zero-lag low-pass filtering of marker trajectories.

Both work on positions only (never on matrices or angles), time-first, in mm. A marker
sample is missing when any of its three coordinates is NaN; a *gap* is a run of missing
samples of one marker, bounded by valid samples on both sides.

Gap filling
-----------
A gap of at most ``max_gap`` frames is filled by a cubic spline (not-a-knot ends) through
the :data:`SPLINE_WINDOW` valid samples nearest to it on each side (fewer where the trial
has fewer), on the frame index as abscissa. The window is local on purpose: a fill depends
on the data near the gap only, so cropping a trial or a bad stretch far away does not change
it; with 8 samples a side the fill of a smooth trajectory no longer differs from a spline
through the whole marker. Only measured samples enter a spline, so one fill never feeds
another. Gaps touching the start or the end of the trial, and longer gaps, stay missing.

Low-pass filter
---------------
``order`` is the order of the whole zero-lag filter: a Butterworth of order ``order/2`` run
forward then backward (:func:`scipy.signal.sosfiltfilt`), the usual meaning of "4th-order
zero-lag Butterworth" in biomechanics. The two passes square the magnitude response, so the
design cutoff is corrected (on the pre-warped frequency axis of the bilinear transform)
for the whole filter to have its half-power (-3 dB) point at ``cutoff_hz``:
``tan(pi f_design / rate) = tan(pi f_c / rate) / (sqrt(2) - 1) ** (1 / order)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from kinematics.errors import KinematicsInputError
from kinematics.jit import kernel

SPLINE_WINDOW = 8
"""Valid samples taken on each side of a gap for its spline."""


def _as_markers(points: np.ndarray, where: str) -> np.ndarray:
    """View as (n_frames, n_markers, 3) float64 (a copy), or refuse the shape."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-1] != 3:
        raise KinematicsInputError(
            f"{where}: expected marker positions of shape (n_frames, 3) or "
            f"(n_frames, ..., 3); found shape {arr.shape}"
        )
    return arr.reshape(arr.shape[0], -1, 3).copy()


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of True in each column of a (n_frames, n_markers) bool array.

    Returns marker index, start and stop (exclusive) frame of every run, ordered by marker
    then start.
    """
    n_markers = mask.shape[1]
    padded = np.zeros((n_markers, mask.shape[0] + 2), dtype=np.int8)
    padded[:, 1:-1] = mask.T
    edges = np.diff(padded, axis=1)
    marker, starts = np.nonzero(edges == 1)
    _, stops = np.nonzero(edges == -1)
    return marker, starts, stops


def missing_samples(points: np.ndarray) -> np.ndarray:
    """True where a marker sample is missing (any coordinate NaN), shape ``points.shape[:-1]``.

    Written as three element-wise tests: ``np.isnan(points).any(axis=-1)`` reduces over a
    length-3 axis, which is several times slower on long trials.
    """
    return np.isnan(points[..., 0]) | np.isnan(points[..., 1]) | np.isnan(points[..., 2])


def stack_markers(arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Markers side by side, time-first, and which of their samples are missing.

    Parameters
    ----------
    arrays : list of ndarray, shape (n_frames, 3)
        float64 positions (contiguous arrays or strided views of a file's columns).

    Returns
    -------
    points : ndarray, shape (n_frames, n_markers, 3)
        A new array; a sample with any coordinate NaN is NaN in all three.
    missing : ndarray of bool, shape (n_frames, n_markers)
    """
    n = len(arrays[0]) if arrays else 0
    points = np.empty((n, len(arrays), 3))
    missing = np.empty((n, len(arrays)), dtype=bool)
    # One compiled call per kind of array (layout, writeable), each with a tuple of one type.
    groups: dict[object, list[int]] = {}
    for i, a in enumerate(arrays):
        groups.setdefault(numba.typeof(a), []).append(i)
    for idx in groups.values():
        _gather(tuple(arrays[i] for i in idx), np.array(idx), points, missing)
    return points, missing


@kernel
def _gather(arrays, columns, points, missing):  # type: ignore[no-untyped-def]
    # Frame by frame: the markers of one frame usually sit side by side in the file's rows.
    for t in range(points.shape[0]):
        for k in range(len(arrays)):
            a, m = arrays[k], columns[k]
            x, y, z = a[t, 0], a[t, 1], a[t, 2]
            gone = np.isnan(x) or np.isnan(y) or np.isnan(z)
            missing[t, m] = gone
            if gone:
                x = y = z = np.nan
            points[t, m, 0], points[t, m, 1], points[t, m, 2] = x, y, z


def any_missing(arrays: Sequence[np.ndarray], n_frames: int) -> np.ndarray:
    """True where any of ``arrays`` (each (n_frames, 3)) misses its sample (any coordinate
    NaN): the OR of their :func:`missing_samples`, one compiled pass per marker."""
    missing = np.zeros(n_frames, dtype=bool)
    for a in arrays:
        a = np.asarray(a, dtype=np.float64)
        if a.shape != (n_frames, 3):
            raise KinematicsInputError(
                f"expected marker positions of shape ({n_frames}, 3); found shape {a.shape}"
            )
        _mark_missing(a, missing)
    return missing


@kernel
def _mark_missing(a, missing):  # type: ignore[no-untyped-def]
    for t in range(a.shape[0]):
        if np.isnan(a[t, 0]) or np.isnan(a[t, 1]) or np.isnan(a[t, 2]):
            missing[t] = True


@kernel
def has_complete_sample(a: np.ndarray) -> bool:
    """True when some row of ``a`` (n_frames, 3) has no NaN."""
    for t in range(a.shape[0]):
        if not (np.isnan(a[t, 0]) or np.isnan(a[t, 1]) or np.isnan(a[t, 2])):
            return True
    return False


def gap_stats(missing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Missing frames and longest run of consecutive missing frames, per marker.

    Parameters
    ----------
    missing : ndarray of bool, shape (n_frames, n_markers)

    Returns
    -------
    missing_frames, longest_gap : ndarray of int, shape (n_markers,)
    """
    missing = np.asarray(missing, dtype=bool)
    count = np.zeros(missing.shape[1], dtype=np.int64)
    longest = np.zeros(missing.shape[1], dtype=np.int64)
    _gap_stats(missing, count, longest)
    return count, longest


@kernel
def _gap_stats(missing, count, longest):  # type: ignore[no-untyped-def]
    run = np.zeros(missing.shape[1], dtype=np.int64)
    for t in range(missing.shape[0]):
        for m in range(missing.shape[1]):
            if missing[t, m]:
                count[m] += 1
                run[m] += 1
                longest[m] = max(longest[m], run[m])
            else:
                run[m] = 0


def fill_gaps(points: np.ndarray, max_gap: int) -> tuple[np.ndarray, np.ndarray]:
    """Fill short gaps of marker trajectories with local cubic splines.

    Parameters
    ----------
    points : ndarray, shape (n_frames, 3) or (n_frames, n_markers, 3)
        Positions in mm, NaN where missing. Not modified.
    max_gap : int
        Longest gap filled, in frames; 0 disables filling.

    Returns
    -------
    filled : ndarray, same shape as ``points``
        A new array. Samples that stay missing are NaN in all three coordinates.
    filled_mask : ndarray of bool, shape ``points.shape[:-1]``
        True where a sample was filled: (n_frames,) or (n_frames, n_markers).

    Raises
    ------
    KinematicsInputError
        Bad shape, or ``max_gap`` not a non-negative integer.
    """
    shape = np.shape(points)
    work = _as_markers(points, "fill_gaps")
    missing = missing_samples(work)
    work[missing] = np.nan
    mask = fill_in_place(work, missing, max_gap)
    return work.reshape(shape), mask.reshape(shape[:-1])


def fill_in_place(work: np.ndarray, missing: np.ndarray, max_gap: int) -> np.ndarray:
    """:func:`fill_gaps` on an array it may overwrite, as :func:`stack_markers` returns it.

    Parameters
    ----------
    work : ndarray, shape (n_frames, n_markers, 3)
        float64, NaN in all three coordinates of every missing sample; filled in place.
    missing : ndarray of bool, shape (n_frames, n_markers)
    max_gap : int
        Longest gap filled, in frames (checked by :func:`fill_gaps`).

    Returns
    -------
    ndarray of bool, shape (n_frames, n_markers)
        True where a sample was filled.
    """
    if isinstance(max_gap, bool) or not isinstance(max_gap, int | np.integer) or max_gap < 0:
        raise KinematicsInputError(
            f"max-gap option: expected a whole number of frames >= 0; found {max_gap!r}"
        )
    n_frames = work.shape[0]
    mask = np.zeros(missing.shape, dtype=bool)
    if max_gap == 0 or not missing.any():
        return mask
    # Imported here, as in lowpass: loading scipy's submodules is a good part of the start-up
    # time of the command line, and most trials need neither.
    from scipy.interpolate import CubicSpline

    marker, starts, stops = _runs(missing)
    keep = (starts > 0) & (stops < n_frames) & (stops - starts <= max_gap)
    marker, starts, stops = marker[keep], starts[keep], stops[keep]

    # Valid samples of every marker in one sorted list, keyed by (marker, frame), so the
    # window of each gap is a slice of it.
    valid_marker, valid_frame = np.nonzero(~missing.T)
    key = valid_marker * (n_frames + 1) + valid_frame
    after = np.searchsorted(key, marker * (n_frames + 1) + stops)  # first valid after gap
    block_start = np.searchsorted(key, marker * (n_frames + 1))
    block_stop = np.searchsorted(key, (marker + 1) * (n_frames + 1))
    k = SPLINE_WINDOW
    full = (after - k >= block_start) & (after + k <= block_stop)

    # Gaps whose windows have the same frame offsets share one spline (with one column per
    # gap), so the number of spline fits is the number of distinct patterns, not of gaps.
    g = np.flatnonzero(full)
    windows = valid_frame[after[g, None] + np.arange(-k, k)]  # (n_gaps, 2k) frame numbers
    patterns, which = np.unique(windows - starts[g, None], axis=0, return_inverse=True)
    which = which.reshape(-1)
    for p, offsets in enumerate(patterns):
        members = g[which == p]
        length = int(offsets[k])  # the first sample after the gap sits at offset = length
        y = work[windows[which == p], marker[members, None]]  # (n_members, 2k, 3)
        spline = CubicSpline(offsets.astype(np.float64), y, axis=1)
        rows = starts[members, None] + np.arange(length)  # (n_members, length)
        work[rows, marker[members, None]] = spline(np.arange(length, dtype=np.float64))
        mask[rows, marker[members, None]] = True

    # Gaps close to the first or last valid samples of their marker: shorter windows.
    for i in np.flatnonzero(~full):
        m, start, stop = marker[i], starts[i], stops[i]
        lo, hi = max(block_start[i], after[i] - k), min(block_stop[i], after[i] + k)
        frames = valid_frame[lo:hi]
        spline = CubicSpline(frames.astype(np.float64), work[frames, m], axis=0)
        work[start:stop, m] = spline(np.arange(start, stop, dtype=np.float64))
        mask[start:stop, m] = True
    return mask


def widen(mask: np.ndarray, reach: int) -> np.ndarray:
    """``mask`` with every True sample spread ``reach`` frames to each side.

    Parameters
    ----------
    mask : ndarray of bool, shape (n_frames, ...)
    reach : int
        Frames each side, 0 or more.

    Returns
    -------
    ndarray of bool, same shape (a new array)
    """
    # Running counts make the cost linear in the frames whatever the reach (a dilation with
    # a structuring element of 2 * reach + 1 frames costs reach times more).
    n = mask.shape[0]
    counts = np.zeros((n + 1, *mask.shape[1:]), dtype=np.int64)
    np.cumsum(mask, axis=0, out=counts[1:])
    index = np.arange(n)
    lo = np.clip(index - reach, 0, n)
    hi = np.clip(index + reach + 1, 0, n)
    return (counts[hi] - counts[lo]) > 0


def lowpass(points: np.ndarray, rate_hz: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Zero-lag Butterworth low-pass filter of marker trajectories.

    Each contiguous run of valid samples of each marker is filtered on its own; runs no
    longer than the filter's pad length (``sosfiltfilt``'s default, 9 samples for order 4)
    are returned unfiltered. Missing samples stay NaN.

    Parameters
    ----------
    points : ndarray, shape (n_frames, ..., 3)
        Positions in mm, NaN where missing. Not modified.
    rate_hz : float
        Frame rate.
    cutoff_hz : float
        Half-power frequency of the whole (forward-backward) filter, ``0 < cutoff < rate/2``.
    order : int
        Order of the whole zero-lag filter, even: ``order/2`` per pass (see module notes).

    Returns
    -------
    ndarray, same shape as ``points``
        A new array; missing samples are NaN in all three coordinates.

    Raises
    ------
    KinematicsInputError
        Cutoff outside (0, rate/2), a rate that is not positive, or an odd order.
    """
    if not np.isfinite(rate_hz) or rate_hz <= 0:
        raise KinematicsInputError(f"low-pass filter: expected a frame rate > 0; found {rate_hz}")
    if not (np.isfinite(cutoff_hz) and 0 < cutoff_hz < rate_hz / 2):
        raise KinematicsInputError(
            f"low-pass filter: expected a cutoff between 0 and half the frame rate "
            f"({rate_hz / 2:g} Hz); found {cutoff_hz} Hz"
        )
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 2 or order % 2:
        raise KinematicsInputError(
            f"low-pass filter: expected an even order >= 2 (forward-backward); found {order!r}"
        )
    from scipy.signal import butter, sosfiltfilt

    per_pass = int(order) // 2
    warped = np.tan(np.pi * cutoff_hz / rate_hz) / (np.sqrt(2.0) - 1.0) ** (1.0 / order)
    design_hz = np.arctan(warped) * rate_hz / np.pi
    sos = butter(per_pass, design_hz, btype="low", output="sos", fs=rate_hz)
    # sosfiltfilt's default pad length; a run must be longer than it.
    padlen = 3 * (2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum())))

    shape = np.shape(points)
    work = _as_markers(points, "lowpass")
    missing = missing_samples(work)
    work[missing] = np.nan
    # Runs of equal length (of any marker) are filtered together, one call per length.
    marker, starts, stops = _runs(~missing)
    lengths = stops - starts
    for length in np.unique(lengths[lengths > padlen]):
        members = np.flatnonzero(lengths == length)
        rows = starts[members, None] + np.arange(length)  # (n_runs, length)
        cols = marker[members, None]
        work[rows, cols] = sosfiltfilt(sos, work[rows, cols], axis=1)
    return work.reshape(shape)
