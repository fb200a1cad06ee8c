"""Signs of the angles on a hand built here by hand, independently of the simulator.

Lab: x distal, y radial, z dorsal (a right hand lying palm down). Flexing a finger turns it
about +y (tip toward -z, volar); moving it ulnarly turns it about -z (tip toward -y).
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinematics import pipeline
from kinematics.capture import Capture, Channel
from kinematics.errors import KinematicsInputError

FINGER_Y = {2: 24.0, 3: 8.0, 4: -8.0, 5: -23.0}
LENGTHS = {2: (42, 25, 20), 3: (46, 28, 21), 4: (43, 27, 20), 5: (34, 20, 18)}


def rotation(axis, degrees):
    return Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis, float)).as_matrix()


def right_hand(thumb_curl=25.0):
    p = {
        "WRC": np.array([0.0, 0, 0]),
        "FRA": np.array([-150.0, 0, 20]),
        "WRA": np.array([0.0, 30, 5]),
        "WRB": np.array([0.0, -30, 5]),
    }
    for f, y in FINGER_Y.items():
        p[f"CMC{f}"] = np.array([25.0, 0.8 * y, 22])
        p[f"MCP{f}"] = np.array([92.0 - abs(f - 2.5) * 3, y, 20])
        x = p[f"MCP{f}"][0]
        for name, length in zip(("PIP", "DIP", "FT"), LENGTHS[f], strict=True):
            x += length
            p[f"{name}{f}"] = np.array([x, y, 18.0])
    # Thumb in a plane parallel to the palm, pointing distal-radial, curling ulnarly.
    direction = np.array([np.cos(np.radians(40)), np.sin(np.radians(40)), 0.0])
    curl = rotation([0, 0, -1], thumb_curl / 2)
    p["CMC1"] = np.array([20.0, 32, 5])
    p["MCP1A"] = p["CMC1"] + 45 * direction
    p["IP1"] = p["MCP1A"] + 32 * (curl @ direction)
    p["FT1"] = p["IP1"] + 25 * (curl @ curl @ direction)
    p["MCP1B"] = p["MCP1A"] + np.array([0.0, 0, 10])
    return p


def turn(points, names, centre, matrix):
    out = dict(points)
    for n in names:
        out[n] = points[centre] + matrix @ (points[n] - points[centre])
    return out


def capture(points, source, side="R", mirror=False):
    chans = []
    for name, p in points.items():
        label = f"{side}{name}" if name in ("WRC", "WRA", "WRB", "FRA") else name
        value = p * np.array([1.0, -1.0, 1.0]) if mirror else p
        chans.append(Channel(f"S:{label}", label, "S", "mm", np.tile(value, (5, 1))))
    return Capture(source, "vicon-csv", 100.0, np.arange(1, 6), "mm", tuple(chans))


def angles_of(task_points, mirror=False):
    ref = right_hand()
    side = "L" if mirror else "R"
    result = pipeline.process_session(
        capture(ref, "ref1.csv", side, mirror),
        capture(ref, "ref2.csv", side, mirror),
        [capture(task_points, "task.csv", side, mirror)],
        pipeline.ProcessOptions(),
    )
    table = result.tasks[0].angles
    return {n: float(table.column(n)[0]) for n in table.names}


FINGER2 = ("PIP2", "DIP2", "FT2")


@pytest.mark.parametrize("mirror", [False, True])
def test_finger_flexion_and_ulnar_deviation_are_positive_on_both_hands(mirror):
    flexed = turn(right_hand(), FINGER2, "MCP2", rotation([0, 1, 0], 30))
    a = angles_of(flexed, mirror)
    assert a["mcp2_flexion"] == pytest.approx(30, abs=0.5)
    assert abs(a["mcp2_abduction"]) < 0.5
    ulnar = turn(right_hand(), FINGER2, "MCP2", rotation([0, 0, -1], 10))
    a = angles_of(ulnar, mirror)
    assert a["mcp2_abduction"] == pytest.approx(10, abs=0.5)
    assert abs(a["mcp2_flexion"]) < 0.5


@pytest.mark.parametrize("mirror", [False, True])
def test_pip_flexion_palmar_cmc5_and_palmar_ulnar_wrist_are_positive(mirror):
    hand = right_hand()
    a = angles_of(turn(hand, ("DIP3", "FT3"), "PIP3", rotation([0, 1, 0], 40)), mirror)
    assert a["pip3_flexion"] == pytest.approx(40, abs=0.5)
    a = angles_of(
        turn(hand, ("MCP5", "PIP5", "DIP5", "FT5"), "CMC5", rotation([0, 1, 0], 10)), mirror
    )
    assert a["cmc5_flexion"] > 5
    hand_markers = [n for n in hand if n not in ("WRC", "WRA", "WRB", "FRA")]
    a = angles_of(turn(hand, hand_markers, "WRC", rotation([0, 1, 0], 20)), mirror)
    assert a["uji_wrist_flexion"] == pytest.approx(20, abs=1)
    a = angles_of(turn(hand, hand_markers, "WRC", rotation([0, 0, -1], 10)), mirror)
    assert a["uji_wrist_deviation"] == pytest.approx(10, abs=1)


@pytest.mark.parametrize("mirror", [False, True])
def test_curling_the_thumb_further_than_in_ref2_is_positive_flexion(mirror):
    a = angles_of(right_hand(thumb_curl=45.0), mirror)
    assert a["mcp1_flexion"] > 5 and a["ip1_flexion"] > 5


def test_a_ref2_whose_thumb_is_not_curled_is_refused_naming_the_file():
    # MCP1 flexed and IP1 hyperextended by as much: planar, but no net curl, so the sign
    # of the plane normal (of every thumb angle) would be left to noise.
    straight = right_hand(thumb_curl=60.0)
    straight["FT1"] = straight["IP1"] + 25 * (straight["MCP1A"] - straight["CMC1"]) / 45
    with pytest.raises(KinematicsInputError, match=r"ref2\.csv: the thumb is not curled"):
        pipeline.process_session(
            capture(right_hand(), "ref1.csv"),
            capture(straight, "ref2.csv"),
            [capture(right_hand(), "task.csv")],
            pipeline.ProcessOptions(),
        )


def test_frames_near_the_zxy_singularity_are_counted_and_warned_about():
    ref = right_hand()
    task = turn(ref, FINGER2, "MCP2", rotation([0, 0, -1], 87))
    result = pipeline.process_session(
        capture(ref, "ref1.csv"),
        capture(ref, "ref2.csv"),
        [capture(task, "task.csv")],
        pipeline.ProcessOptions(),
    )
    qc = result.tasks[0].qc
    assert qc["near_gimbal_frames"] == {"MCP2": 5}
    assert any("MCP2" in w and "singularity" in w for w in qc["warnings"])
    assert result.tasks[0].angles.column("mcp2_abduction")[0] > 85
