"""What the synthetic subject does: static references, a grasp, the forearm and the arm.

Hand angles are in degrees, named as :data:`kinematics.angles.HAND_ANGLES`, and every one is
0 in the reference posture of :mod:`kinematics.synthetic_hand`. Ref1 and Ref2 hold the
joints each of them calibrates at 0; the task goes from the reference to a grasp and back
along minimum-jerk profiles whose amplitudes and timing a seed draws. The forearm carries
the hand rigidly through the lab, and the Vicon Upper Limb outputs of the task are made up
to go with that motion.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kinematics.angles import HAND_ANGLES
from kinematics.synthetic_hand import FINGERS, axis_angle, rotation


def _min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def bump(tau: np.ndarray, timing: Any) -> np.ndarray:
    """0 -> 1 -> 0 with minimum-jerk ramps; ``timing`` = (on, reached, release, off) in [0, 1]."""
    on, reached, release, off = timing
    return _min_jerk((tau - on) / (reached - on)) - _min_jerk((tau - release) / (off - release))


def zero_angles(n: int) -> dict[str, np.ndarray]:
    """Every hand angle at 0 over ``n`` frames: the reference posture."""
    return {a.name: np.zeros(n) for a in HAND_ANGLES}


def static_angles(which: str, n: int) -> dict[str, np.ndarray]:
    """Ref1: fingers, CMC4/5 and wrist at 0, thumb flat beside the index. Ref2: thumb at 0."""
    ang = zero_angles(n)
    if which == "ref1":
        values = {
            "cmc1_flexion": -10.0,
            "cmc1_abduction": 20.0,
            "cmc1_rotation": -30.0,
            "mcp1_flexion": -5.0,
            "ip1_flexion": -5.0,
        }
    else:
        values = {"uji_wrist_flexion": -10.0, "uji_wrist_deviation": 5.0}
        for f in FINGERS:
            values |= {f"mcp{f}_flexion": 15.0, f"pip{f}_flexion": 15.0, f"dip{f}_flexion": 10.0}
    for name, v in values.items():
        ang[name] += v
    return ang


def grasp_amplitudes(rng: np.random.Generator, cmc45: float) -> dict[str, float]:
    """Peak grasp angles (degrees); the draw order is fixed so a seed gives one hand."""
    amp: dict[str, float] = {}
    for f in FINGERS:
        amp[f"mcp{f}_flexion"] = rng.uniform(35.0, 65.0)
        amp[f"mcp{f}_abduction"] = rng.uniform(-10.0, 10.0)
        amp[f"pip{f}_flexion"] = rng.uniform(45.0, 80.0)
        amp[f"dip{f}_flexion"] = rng.uniform(15.0, 45.0)
    amp["cmc1_flexion"] = rng.uniform(15.0, 35.0)
    amp["cmc1_abduction"] = rng.uniform(-30.0, -10.0)
    amp["cmc1_rotation"] = rng.uniform(10.0, 30.0)
    amp["mcp1_flexion"] = rng.uniform(10.0, 35.0)
    amp["mcp1_abduction"] = rng.uniform(-8.0, 8.0)
    amp["ip1_flexion"] = rng.uniform(10.0, 45.0)
    amp["uji_wrist_flexion"] = rng.choice([-1.0, 1.0]) * rng.uniform(10.0, 20.0)
    amp["uji_wrist_deviation"] = rng.choice([-1.0, 1.0]) * rng.uniform(5.0, 15.0)
    amp["uji_wrist_rotation"] = rng.uniform(-5.0, 5.0)
    amp["cmc4_flexion"] = 0.5 * cmc45
    amp["cmc5_flexion"] = cmc45
    return {k: float(v) for k, v in amp.items()}


def timings(rng: np.random.Generator, names: Any) -> dict[str, tuple[float, ...]]:
    """A :func:`bump` timing for each name, drawn in the order of ``names``."""
    lows, highs = (0.05, 0.40, 0.55, 0.85), (0.15, 0.48, 0.62, 0.95)
    return {
        k: tuple(float(rng.uniform(lo, hi)) for lo, hi in zip(lows, highs, strict=True))
        for k in names
    }


def _columns(*axes: Any) -> np.ndarray:
    return np.array(axes, dtype=float).T


# Forearm orientations in the lab (z up, y forward): palm down on the table, and semi-prone
# (palm facing medially, thumb up).
_R_TABLE = _columns((0, 0, -1), (0, -1, 0), (-1, 0, 0))
_R_SEMI = _columns((-1, 0, 0), (0, -1, 0), (0, 0, 1))


def _wrist_pose(rot: np.ndarray, origin: np.ndarray) -> np.ndarray:
    out = np.zeros(rot.shape[:-2] + (4, 4))
    out[..., :3, :3], out[..., :3, 3], out[..., 3, 3] = rot, origin, 1.0
    return out


def static_wrist(which: str, n: int) -> np.ndarray:
    """The still forearm of Ref1 (palm down on the table) or Ref2 (semi-prone), ``n`` frames."""
    if which == "ref1":
        rot, origin = _R_TABLE, np.array([300.0, 100.0, 780.0])
    else:
        rot = axis_angle(np.array([0.0, 0.0, 1.0]), np.array([30.0]))[0, :3, :3] @ _R_SEMI
        rot = rot @ rotation(1, -20.0)[:3, :3]
        origin = np.array([120.0, 380.0, 960.0])
    return np.tile(_wrist_pose(rot, origin), (n, 1, 1))


def task_wrist(tau: np.ndarray, pronation: np.ndarray) -> np.ndarray:
    """The forearm carries the hand rigidly: ~400 mm of transport and ~45° of turn."""
    axis = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    rot = axis_angle(axis, 45.0 * _min_jerk(tau))[:, :3, :3] @ _R_SEMI
    rot = rot @ rotation(1, -35.0 * pronation)[:, :3, :3]
    origin = np.array([250.0, 150.0, 850.0]) + _min_jerk(tau)[:, None] * [-180.0, 320.0, 140.0]
    return _wrist_pose(rot, origin)


def arm_outputs(tau: np.ndarray, pronation: np.ndarray, ang: dict[str, np.ndarray]):
    """Vicon Upper Limb outputs (degrees, 3 components each); the wrist carries the truth."""
    reach, lift = _min_jerk(tau), bump(tau, (0.05, 0.45, 0.6, 0.95))
    return {
        "ShoulderAngles": np.stack([35 + 20 * reach, 30 + 18 * lift, 12 - 10 * reach], axis=1),
        "ElbowAngles": np.stack(
            [95 - 40 * reach, 10 + 35 * pronation, 3 * np.sin(np.pi * tau)], axis=1
        ),
        "WristAngles": np.stack(
            [ang["uji_wrist_flexion"], ang["uji_wrist_rotation"], ang["uji_wrist_deviation"]],
            axis=1,
        ),
    }
