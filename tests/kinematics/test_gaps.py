import numpy as np
import pytest

from kinematics.errors import KinematicsInputError
from kinematics.gaps import SPLINE_WINDOW, any_missing, fill_gaps, lowpass, missing_samples

RATE = 100.0


def cubic_marker(n: int = 60) -> np.ndarray:
    """A marker moving along a cubic polynomial in each coordinate: (n, 3) mm."""
    t = np.arange(n, dtype=np.float64)
    return np.stack([0.002 * t**3 - 0.1 * t**2 + t, 5.0 + 0.5 * t, 0.001 * t**3], axis=1)


def sine_marker(n: int = 300, hz: float = 0.5, amp: float = 20.0) -> np.ndarray:
    t = np.arange(n) / RATE
    return np.stack(
        [amp * np.sin(2 * np.pi * hz * t), amp * np.cos(2 * np.pi * hz * t), 3.0 * t], axis=1
    )


def with_gap(points: np.ndarray, start: int, stop: int) -> np.ndarray:
    out = points.copy()
    out[start:stop] = np.nan
    return out


# --- fill_gaps --------------------------------------------------------------------------


def test_it_fills_a_short_gap_of_a_cubic_trajectory_exactly():
    truth = cubic_marker()
    filled, mask = fill_gaps(with_gap(truth, 20, 30), max_gap=10)
    np.testing.assert_allclose(filled, truth, atol=1e-9)
    assert mask.shape == (60,)
    np.testing.assert_array_equal(np.flatnonzero(mask), np.arange(20, 30))


def test_it_reproduces_a_smooth_sine_inside_a_short_gap_to_a_thousandth_of_a_mm():
    truth = sine_marker()
    filled, _ = fill_gaps(with_gap(truth, 140, 146), max_gap=10)
    assert np.max(np.abs(filled[140:146] - truth[140:146])) < 1e-3


def test_it_leaves_gaps_longer_than_max_gap_missing():
    truth = cubic_marker()
    points = with_gap(with_gap(truth, 5, 15), 30, 41)  # 10 frames, then 11 frames
    filled, mask = fill_gaps(points, max_gap=10)
    np.testing.assert_allclose(filled[5:15], truth[5:15], atol=1e-9)
    assert np.isnan(filled[30:41]).all()
    np.testing.assert_array_equal(np.flatnonzero(mask), np.arange(5, 15))


def test_it_leaves_gaps_at_the_start_and_the_end_missing():
    points = with_gap(with_gap(cubic_marker(), 0, 3), 57, 60)
    filled, mask = fill_gaps(points, max_gap=10)
    assert np.isnan(filled[:3]).all() and np.isnan(filled[57:]).all()
    assert not np.isnan(filled[3:57]).any()
    assert not mask.any()


def test_the_mask_marks_exactly_the_filled_samples_of_each_marker():
    truth = np.stack([cubic_marker(), cubic_marker() + 1.0, cubic_marker() - 1.0], axis=1)
    points = truth.copy()
    points[10:12, 0] = np.nan  # filled
    points[40:52, 1] = np.nan  # too long
    points[0:2, 2] = np.nan  # at the start
    points[25, 2] = np.nan  # filled
    filled, mask = fill_gaps(points, max_gap=10)
    expected = np.zeros((60, 3), dtype=bool)
    expected[10:12, 0] = True
    expected[25, 2] = True
    np.testing.assert_array_equal(mask, expected)
    np.testing.assert_allclose(filled[mask], truth[mask], atol=1e-9)
    np.testing.assert_array_equal(
        np.isnan(filled).any(axis=-1), np.isnan(points).any(axis=-1) & ~mask
    )


def test_a_sample_with_one_nan_coordinate_is_missing_as_a_whole():
    truth = cubic_marker()
    points = truth.copy()
    points[20, 1] = np.nan
    points[50, 2] = np.nan
    filled, mask = fill_gaps(points, max_gap=0)
    assert np.isnan(filled[20]).all() and np.isnan(filled[50]).all()
    filled, mask = fill_gaps(points, max_gap=1)
    np.testing.assert_allclose(filled[[20, 50]], truth[[20, 50]], atol=1e-9)
    np.testing.assert_array_equal(np.flatnonzero(mask), [20, 50])


def test_max_gap_zero_disables_filling():
    points = with_gap(cubic_marker(), 20, 22)
    filled, mask = fill_gaps(points, max_gap=0)
    np.testing.assert_array_equal(filled, points)
    assert not mask.any()


def test_a_fill_depends_only_on_samples_near_the_gap():
    points = with_gap(sine_marker(), 140, 146)
    changed = points.copy()
    changed[140 - SPLINE_WINDOW - 5] += 50.0  # outside the window before the gap
    changed[146 + SPLINE_WINDOW + 5] -= 50.0  # and after it
    a, _ = fill_gaps(points, max_gap=10)
    b, _ = fill_gaps(changed, max_gap=10)
    np.testing.assert_array_equal(a[140:146], b[140:146])


def test_fill_gaps_does_not_modify_its_input():
    points = with_gap(cubic_marker(), 20, 25)
    before = points.copy()
    filled, _ = fill_gaps(points, max_gap=10)
    np.testing.assert_array_equal(points, before)
    assert not np.shares_memory(filled, points)


def test_fill_gaps_refuses_a_negative_max_gap_and_a_bad_shape():
    with pytest.raises(KinematicsInputError, match="max-gap.*found -1"):
        fill_gaps(cubic_marker(), max_gap=-1)
    with pytest.raises(KinematicsInputError, match=r"found shape \(60, 2\)"):
        fill_gaps(np.zeros((60, 2)), max_gap=3)


# --- lowpass ----------------------------------------------------------------------------


def test_it_keeps_a_1hz_sine_and_removes_30hz_noise():
    t = np.arange(1000) / RATE
    slow = 10.0 * np.sin(2 * np.pi * 1.0 * t)
    noise = 2.0 * np.sin(2 * np.pi * 30.0 * t)
    points = np.stack([slow + noise, slow, noise], axis=1)
    out = lowpass(points, RATE, 6.0)
    mid = slice(100, 900)
    np.testing.assert_allclose(out[mid, 0], slow[mid], atol=0.02)  # zero lag: no phase shift
    np.testing.assert_allclose(out[mid, 1], slow[mid], atol=0.02)
    assert np.max(np.abs(out[mid, 2])) < 0.01  # 30 Hz down to under 0.5 %


def test_the_whole_filter_has_its_half_power_point_at_the_cutoff():
    t = np.arange(4000) / RATE
    sine = np.sin(2 * np.pi * 6.0 * t)
    out = lowpass(np.stack([sine, sine, sine], axis=1), RATE, 6.0)
    mid = slice(500, 3500)
    gain = np.sum(out[mid, 0] * sine[mid]) / np.sum(sine[mid] ** 2)  # in-phase amplitude
    assert gain == pytest.approx(np.sqrt(0.5), abs=2e-3)


def test_lowpass_filters_each_valid_run_and_keeps_nan_where_it_was():
    t = np.arange(300) / RATE
    slow = 10.0 * np.sin(2 * np.pi * t)
    noisy = slow + 2.0 * np.sin(2 * np.pi * 30.0 * t)
    points = np.stack([noisy, slow, slow], axis=1)[:, None, :].repeat(2, axis=1)
    points[100:110, 0] = np.nan  # marker 0: valid 0-100, 110-115 (short), 120-300
    points[115, 0, 1] = np.nan
    points[116:120, 0] = np.nan
    out = lowpass(points, RATE, 6.0)
    np.testing.assert_array_equal(
        np.isnan(out[:, 0]).all(axis=-1), np.isnan(points[:, 0]).any(axis=-1)
    )
    assert not np.isnan(out[:, 0]).any(axis=-1)[~np.isnan(points[:, 0]).any(axis=-1)].any()
    np.testing.assert_array_equal(out[110:115, 0], points[110:115, 0])  # 5 samples: unfiltered
    np.testing.assert_allclose(out[20:80, 0, 0], slow[20:80], atol=0.02)
    np.testing.assert_allclose(out[150:280, 0, 0], slow[150:280], atol=0.02)
    # The gap of marker 0 does not touch marker 1, filtered as one run.
    np.testing.assert_allclose(out[100:110, 1, 0], slow[100:110], atol=0.02)


def test_lowpass_does_not_modify_its_input():
    points = with_gap(sine_marker(), 50, 60)
    before = points.copy()
    lowpass(points, RATE, 6.0)
    np.testing.assert_array_equal(points, before)


def test_lowpass_refuses_a_cutoff_at_half_the_rate_or_above():
    with pytest.raises(KinematicsInputError, match=r"half the frame rate \(50 Hz\); found 50"):
        lowpass(sine_marker(), RATE, 50.0)
    with pytest.raises(KinematicsInputError, match="found 0"):
        lowpass(sine_marker(), RATE, 0.0)


def test_lowpass_refuses_an_odd_order():
    with pytest.raises(KinematicsInputError, match="even order.*found 3"):
        lowpass(sine_marker(), RATE, 6.0, order=3)


def test_widening_a_mask_flags_reach_frames_each_side_like_a_dilation():
    from scipy.ndimage import binary_dilation

    from kinematics.gaps import widen

    rng = np.random.default_rng(4)
    mask = rng.random((300, 5)) > 0.97
    for reach in (0, 1, 7, 400):
        expected = binary_dilation(mask, structure=np.ones((2 * reach + 1, 1), dtype=bool))
        np.testing.assert_array_equal(widen(mask, reach), expected)
    before = mask.copy()
    widen(mask, 3)
    np.testing.assert_array_equal(mask, before)


def test_any_missing_is_the_or_of_every_markers_missing_samples():
    rng = np.random.default_rng(6)
    table = rng.normal(size=(500, 4, 3))
    table[rng.random(table.shape) < 0.02] = np.nan  # single coordinates missing
    table[10, 2] = [np.inf, -np.inf, 1.0]  # infinite, not missing
    markers = [table[:, 0], table[:, 1], np.ascontiguousarray(table[:, 2]), table[:, 3]]
    expected = np.zeros(500, dtype=bool)
    for m in markers:
        expected |= missing_samples(m)
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(any_missing(markers, 500), expected)
    with pytest.raises(KinematicsInputError, match=r"\(500, 3\)"):
        any_missing([table[:, 0], table[:10, 1]], 500)
