import json

import numpy as np
import pytest

from kinematics.errors import KinematicsInputError
from kinematics.static import as_frames, reduce_static

NAN = np.nan


def ref_points() -> dict[str, np.ndarray]:
    return {
        # Median (1, 2, 3); distances from it 0, 0, 0, 3, 4 -> RMS sqrt(25/5) = sqrt(5).
        "CMC2": np.array(
            [[1, 2, 3], [1, 2, 3], [1, 2, 3], [4, 2, 3], [1, 2, -1]], dtype=np.float64
        ),
        # Present in 3 of 5 frames (one sample only partly missing); median per coordinate.
        "FT1": np.array(
            [[10, 0, 5], [NAN, NAN, NAN], [12, 1, 5], [11, 4, 6], [0, NAN, 0]], dtype=np.float64
        ),
        # Present in 2 of 5 frames.
        "CMC3": np.array([[NAN] * 3, [NAN] * 3, [NAN] * 3, [2, 2, 2], [2, 2, 2]], dtype=np.float64),
    }


def test_the_pose_is_the_per_coordinate_median_of_present_frames():
    pose = reduce_static(ref_points(), source="ref1.csv", role="Ref1", required=["CMC2"])
    np.testing.assert_array_equal(pose.pose["CMC2"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(pose.pose["FT1"], [11.0, 1.0, 5.0])
    np.testing.assert_array_equal(pose.pose["CMC3"], [2.0, 2.0, 2.0])
    assert pose.pose["CMC2"].shape == (3,)
    assert pose.n_frames == 5


def test_the_spread_is_the_rms_distance_from_the_median():
    pose = reduce_static(ref_points(), source="ref1.csv", role="Ref1", required=[])
    assert pose.spread_mm["CMC2"] == pytest.approx(np.sqrt(5.0))
    # FT1 samples from (11, 1, 5): distances^2 1+1+0, 1+0+0, 0+9+1 -> sqrt(13/3).
    assert pose.spread_mm["FT1"] == pytest.approx(np.sqrt(13.0 / 3.0))
    assert pose.spread_mm["CMC3"] == 0.0


def test_it_reports_the_fraction_of_frames_where_each_marker_is_present():
    pose = reduce_static(ref_points(), source="ref1.csv", role="Ref1", required=[])
    assert pose.present_fraction == {"CMC2": 1.0, "FT1": 0.6, "CMC3": 0.4}


def test_qc_warns_of_a_large_spread_and_a_low_presence_and_is_json_ready():
    qc = reduce_static(ref_points(), source="ref1.csv", role="Ref1", required=[]).qc()
    json.dumps(qc)
    assert qc["markers"]["CMC2"] == {"spread_mm": round(np.sqrt(5.0), 4), "present_fraction": 1.0}
    warnings = qc["warnings"]
    assert len(warnings) == 3
    assert any("CMC2" in w and "2.24 mm" in w for w in warnings)  # spread > 2 mm
    assert any("FT1" in w and "2.08 mm" in w for w in warnings)
    assert any("CMC3" in w and "40%" in w for w in warnings)  # present < 50 %
    assert all(w.startswith("ref1.csv: Ref1") for w in warnings)


def test_a_still_marker_gives_no_warning():
    still = {"CMC2": np.tile([1.0, 2.0, 3.0], (10, 1))}
    assert (
        reduce_static(still, source="r.csv", role="Ref1", required=["CMC2"]).qc()["warnings"] == []
    )


def test_it_refuses_a_required_marker_absent_in_every_frame():
    points = ref_points()
    points["MCP2"] = np.full((5, 3), NAN)
    with pytest.raises(KinematicsInputError) as err:
        reduce_static(points, source="ref2.csv", role="Ref2", required=["CMC2", "MCP2"])
    message = str(err.value)
    assert message.startswith("ref2.csv: Ref2 lacks marker MCP2")
    assert "absent in every frame" in message


def test_it_refuses_a_required_marker_the_capture_does_not_have():
    with pytest.raises(KinematicsInputError, match="ref1.csv: Ref1 lacks marker FT5"):
        reduce_static(ref_points(), source="ref1.csv", role="Ref1", required=["FT5"])


def test_an_optional_marker_absent_throughout_is_left_out_of_the_pose():
    points = ref_points()
    points["CMC4"] = np.full((5, 3), NAN)
    pose = reduce_static(points, source="ref1.csv", role="Ref1", required=["CMC2"])
    assert "CMC4" not in pose.pose and "CMC4" not in pose.spread_mm
    assert pose.present_fraction["CMC4"] == 0.0
    assert pose.qc()["markers"]["CMC4"] == {"spread_mm": None, "present_fraction": 0.0}


def test_it_refuses_markers_of_different_lengths():
    points = ref_points()
    points["FT2"] = np.zeros((4, 3))
    with pytest.raises(
        KinematicsInputError, match=r"ref1.csv: Ref1 marker FT2.*\(4, 3\).*\(5, 3\)"
    ):
        reduce_static(points, source="ref1.csv", role="Ref1", required=[])


def test_reduce_static_does_not_modify_its_input():
    points = ref_points()
    before = {k: v.copy() for k, v in points.items()}
    pose = reduce_static(points, source="ref1.csv", role="Ref1", required=[])
    for k in points:
        np.testing.assert_array_equal(points[k], before[k])
        assert not np.shares_memory(pose.pose[k], points[k])


def test_as_frames_repeats_a_pose_as_a_capture():
    frames = as_frames({"CMC2": np.array([1.0, 2.0, 3.0])}, n=4)
    assert frames["CMC2"].shape == (4, 3)
    np.testing.assert_array_equal(frames["CMC2"], np.tile([1.0, 2.0, 3.0], (4, 1)))
    assert as_frames({"FT1": np.zeros(3)})["FT1"].shape == (1, 3)
    with pytest.raises(KinematicsInputError, match="found 0"):
        as_frames({"FT1": np.zeros(3)}, n=0)
