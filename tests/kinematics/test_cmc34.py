import numpy as np
import pytest

from kinematics.cmc34 import apply_cmc34, resolve_cmc34
from kinematics.errors import KinematicsInputError


def palm(cmc3: bool = True, cmc4: bool = True) -> dict[str, np.ndarray]:
    pts = {
        "CMC2": np.array([[0.0, 0.0, 0.0], [3.0, 3.0, 3.0], [np.nan, 0.0, 0.0]]),
        "CMC5": np.array([[30.0, 60.0, 90.0], [6.0, 6.0, 6.0], [1.0, 1.0, 1.0]]),
    }
    if cmc3:
        pts["CMC3"] = np.full((3, 3), 7.0)
    if cmc4:
        pts["CMC4"] = np.full((3, 3), 8.0)
    return pts


def test_it_interpolates_cmc3_and_cmc4_at_thirds_of_cmc2_cmc5():
    out, prov = apply_cmc34(palm(cmc3=False, cmc4=False), "auto", source="ref1.csv")
    assert prov == {"CMC3": "interpolated", "CMC4": "interpolated"}
    np.testing.assert_allclose(out["CMC3"][:2], [[10.0, 20.0, 30.0], [4.0, 4.0, 4.0]])
    np.testing.assert_allclose(out["CMC4"][:2], [[20.0, 40.0, 60.0], [5.0, 5.0, 5.0]])
    assert np.isnan(out["CMC3"][2, 0]) and np.isnan(out["CMC4"][2, 0])


def test_auto_keeps_measured_cmc3_and_cmc4():
    out, prov = apply_cmc34(palm(), "auto", source="ref1.csv")
    assert prov == {"CMC3": "measured", "CMC4": "measured"}
    np.testing.assert_array_equal(out["CMC3"], np.full((3, 3), 7.0))


def test_auto_interpolates_both_when_one_is_missing_in_every_frame():
    pts = palm()
    pts["CMC4"] = np.full((3, 3), np.nan)
    out, prov = apply_cmc34(pts, "auto", source="ref1.csv")
    assert prov == {"CMC3": "interpolated", "CMC4": "interpolated"}
    np.testing.assert_allclose(out["CMC3"][0], [10.0, 20.0, 30.0])


def test_interpolate_replaces_measured_markers():
    out, prov = apply_cmc34(palm(), "interpolate", source="ref1.csv")
    assert prov["CMC3"] == "interpolated"
    np.testing.assert_allclose(out["CMC4"][0], [20.0, 40.0, 60.0])


def test_measured_refuses_a_capture_without_cmc4():
    with pytest.raises(KinematicsInputError, match="grasp.csv.*CMC3 present, CMC4 absent"):
        apply_cmc34(palm(cmc4=False), "measured", source="grasp.csv")


def test_interpolation_refuses_a_capture_without_cmc5():
    pts = palm(cmc3=False)
    del pts["CMC5"]
    with pytest.raises(KinematicsInputError, match="grasp.csv.*marker CMC5 is missing"):
        apply_cmc34(pts, "auto", source="grasp.csv")


def test_apply_cmc34_does_not_touch_its_input():
    pts = palm()
    before = {k: v.copy() for k, v in pts.items()}
    out, _ = apply_cmc34(pts, "interpolate", source="ref1.csv")
    assert set(pts) == set(before)
    for k in pts:
        np.testing.assert_array_equal(pts[k], before[k])
        assert not np.shares_memory(out[k], pts[k])


def test_it_refuses_an_unknown_cmc34_mode():
    with pytest.raises(KinematicsInputError, match="auto, measured, interpolate; found 'guess'"):
        apply_cmc34(palm(), "guess", source="ref1.csv")
    with pytest.raises(KinematicsInputError, match="found 'guess'"):
        resolve_cmc34("guess", [palm()])


def test_the_session_interpolates_when_any_capture_lacks_cmc3_or_cmc4():
    assert resolve_cmc34("auto", [palm(), palm(cmc3=False), palm()]) == "interpolate"
    assert resolve_cmc34("auto", [palm(), palm()]) == "measured"
    assert resolve_cmc34("interpolate", [palm()]) == "interpolate"
    assert resolve_cmc34("measured", [palm(cmc4=False)]) == "measured"
