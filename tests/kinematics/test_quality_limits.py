"""Angles beyond their physiological range: which frames are flagged and what is said."""

from __future__ import annotations

import numpy as np

from kinematics.angles import LIMITS
from kinematics.quality import taskcheck


def test_angles_beyond_their_limits_flag_their_frames_and_are_counted_per_angle():
    names = ["pip3_flexion", "not_an_angle", "mcp2_flexion", "ip1_flexion"]
    n = 400
    frames = np.arange(101, 101 + n)
    values = np.zeros((n, len(names)))
    high = LIMITS["pip3_flexion"][1]
    values[10:20, 0] = high + 1.0  # 10 frames
    values[15:18, 1] = 1e6  # no limits: never flagged
    values[300:305, 2] = LIMITS["mcp2_flexion"][0] - 0.5  # 5 frames
    values[50, 3] = np.nan  # missing: never beyond
    values = np.asfortranarray(values)  # a task's table is stored column by column
    found = taskcheck.check_task(
        {},
        frames=frames,
        source="grasp.csv",
        lengths={},
        reference_pose={},
        angle_names=names,
        angle_values=values,
    )
    flags = found.flags
    expected = np.zeros(n, dtype=bool)
    expected[10:20] = expected[300:305] = True
    np.testing.assert_array_equal((flags & taskcheck.FLAG_LIMITS) > 0, expected)
    (finding,) = [f for f in found.findings if f.code == "task.limits"]
    assert finding.frames == ((111, 120), (401, 405))
    assert "(15 frames)" in finding.message
    # the angle with the most frames first
    assert finding.message.index("pip3_flexion in 10 frames") < finding.message.index(
        "mcp2_flexion in 5 frames"
    )
    assert "not_an_angle" not in finding.message and "ip1_flexion" not in finding.message


def test_angles_within_their_limits_say_nothing():
    names = ["pip3_flexion", "mcp2_flexion"]
    values = np.full((50, 2), 10.0)
    values[7, 1] = np.nan
    found = taskcheck.check_task(
        {},
        frames=np.arange(50),
        source="grasp.csv",
        lengths={},
        reference_pose={},
        angle_names=names,
        angle_values=values,
    )
    assert not [f for f in found.findings if f.code == "task.limits"]
    assert not (found.flags & taskcheck.FLAG_LIMITS).any()
