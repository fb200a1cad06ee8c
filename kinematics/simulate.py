"""Synthetic sessions from a forward-kinematics hand: the ground truth recovery is tested on.

The hand, its geometry and its forward kinematics are :mod:`kinematics.synthetic_hand`; what
the subject does with it (the static references, the grasp, the forearm's path and the arm
outputs) is :mod:`kinematics.synthetic_motion`. This module puts a session together from the
two: it turns the markers into captures, with optional noise, keeps the true angles and
segment frames beside them, and writes the session as a lab would hand it over.

Left hands are generated as right hands and every marker is mirrored through the lab plane
x = 0 (deliberately not the plane the recovery mirrors through).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kinematics.angles import MOT_ARM_COLUMNS
from kinematics.capture import Capture, Channel
from kinematics.errors import KinematicsInputError
from kinematics.io.vicon_csv_writer import write_vicon_csv
from kinematics.synthetic_hand import FINGERS, geometry_record, pose, subject_geometry
from kinematics.synthetic_motion import (
    arm_outputs,
    bump,
    grasp_amplitudes,
    static_angles,
    static_wrist,
    task_wrist,
    timings,
    zero_angles,
)

SUBJECT = "SIM01"
STATIC_FRAMES = 60


@dataclass(frozen=True)
class SimulatedSession:
    """One synthetic session and its truth.

    Attributes
    ----------
    ref1, ref2, task : Capture
        The two static references and the task, markers in millimetres.
    true_angles : dict of str to ndarray, each shape (n_frames,)
        Task angles in degrees: every name of :data:`kinematics.angles.HAND_ANGLES` (0 for
        a degree of freedom the joint lacks) and the 7 arm columns.
    reference_angles : dict of str to dict of str to float
        ``"ref1"`` and ``"ref2"``: the constant hand angles of each static capture.
    segment_frames : dict of str to dict of str to ndarray, each shape (n_frames, 4, 4)
        ``"ref1"``, ``"ref2"``, ``"task"``: lab transforms of ``wrist``, ``metacarpal1..5``,
        ``proximal1..5``, ``middle2..5``, ``distal1..5``. For a left hand they are the
        mirrored right-hand frames with Z negated (X volar, Y proximal, Z ulnar), so they
        stay proper rotations; their abduction and axial angles change sign.
    hand : str
        ``"right"`` or ``"left"``.
    params : dict
        JSON-ready: seed, options, scale, geometry, amplitudes.
    """

    ref1: Capture
    ref2: Capture
    task: Capture
    true_angles: dict[str, np.ndarray]
    reference_angles: dict[str, dict[str, float]]
    segment_frames: dict[str, dict[str, np.ndarray]]
    hand: str
    params: dict[str, Any]


# --- captures --------------------------------------------------------------------------

_WRIST_MARKERS = ("WRA", "WRB", "WRC", "FRA")
_HAND_MARKERS = ("CMC1", "MCP1A", "MCP1B", "IP1", "FT1") + tuple(
    f"{j}{f}" for f in FINGERS for j in ("CMC", "MCP", "PIP", "DIP", "FT")
)
_MIRROR = np.diag([-1.0, 1.0, 1.0, 1.0])  # the lab plane x = 0
_FLIP_Z = np.diag([1.0, 1.0, -1.0, 1.0])


def _capture(
    source: str,
    markers: dict[str, np.ndarray],
    rate_hz: float,
    side: str,
    noise: tuple[np.random.Generator, float],
    omit_cmc34: bool,
    outputs: dict[str, np.ndarray] | None = None,
) -> Capture:
    rng, sigma = noise
    names = [(f"{side}{w}", w) for w in _WRIST_MARKERS] + [(h, h) for h in _HAND_MARKERS]
    channels = []
    for label, key in names:
        values = markers[key]
        if sigma > 0.0:
            # Drawn before omitting CMC3/CMC4 so the other markers get the same noise.
            values = values + rng.normal(0.0, sigma, values.shape)
        if omit_cmc34 and key in ("CMC3", "CMC4"):
            continue
        if side == "L":
            values = values * _MIRROR.diagonal()[:3]
        channels.append(Channel(f"{SUBJECT}:{label}", label, SUBJECT, "mm", values))
    model = tuple(
        Channel(f"{SUBJECT}:{side}{k}", f"{side}{k}", SUBJECT, "deg", v)
        for k, v in (outputs or {}).items()
    )
    n = next(iter(markers.values())).shape[0]
    return Capture(
        source, "vicon-csv", float(rate_hz), np.arange(1, n + 1), "mm", tuple(channels), model
    )


# --- public API ------------------------------------------------------------------------


def simulate_session(
    *,
    seed: int = 0,
    hand: str = "right",
    omit_cmc34: bool = False,
    noise_mm: float = 0.0,
    duration_s: float = 3.0,
    rate_hz: float = 100.0,
    posture: str = "grasp",
    cmc45_amplitude_deg: float = 0.0,
    mcp1b_angle_deg: float = 0.0,
    cmc34_offset_mm: float | Sequence[float] = 0.0,
    axial: bool = True,
) -> SimulatedSession:
    """Generate Ref1, Ref2 and one task of a synthetic subject, with the true angles.

    Parameters
    ----------
    seed : int
        Draws the subject's size (overall scale 0.9–1.1, segment lengths ±4 %), the grasp
        amplitudes and timing, and the marker noise; the same seed gives the same session.
    hand : {"right", "left"}
        A left hand is the right hand mirrored through the lab plane x = 0.
    omit_cmc34 : bool
        Leave the CMC3 and CMC4 markers out of every capture.
    noise_mm : float
        Standard deviation of independent Gaussian noise on every marker coordinate of
        every frame (static captures included), millimetres.
    duration_s, rate_hz : float
        Task length and frame rate; the task has ``round(duration_s * rate_hz)`` frames and
        the static captures 60.
    posture : {"grasp", "reference"}
        ``"grasp"``: minimum-jerk profiles from the reference to a grasp and back.
        ``"reference"``: every hand angle stays 0 (the hand still moves in the lab).
    cmc45_amplitude_deg : float
        Peak CMC5 flexion of the grasp (CMC4 gets half); 0 keeps the recovery exact.
    mcp1b_angle_deg : float
        Angle of MCP1B about the thumb metacarpal's long axis, from its +Z (the Ref2 plane
        normal) toward its +X; 0 keeps MCP1 and IP1 exact.
    cmc34_offset_mm : float or sequence of 3 floats
        Displacement of the CMC3 and CMC4 markers off the CMC2–CMC5 line, millimetres. A
        number moves them dorsally, along −X of their own metacarpal frames (perpendicular to
        the line); three numbers are a displacement in those frames (X volar, Y proximal,
        Z radial). Metacarpals 3 and 4 are the frames the displaced markers define, and the
        palm hangs from metacarpal 3 as always.
    axial : bool
        False holds every axial rotation of the task (``*_rotation``: CMC1 and the UJI
        wrist) at 0, for models without axial coordinates such as the OpenSim model. The
        amplitudes are still drawn, so a seed gives the same hand and the same other angles.

    Returns
    -------
    SimulatedSession
    """
    offset, n = _check_arguments(
        seed, hand, posture, rate_hz, noise_mm, cmc34_offset_mm, duration_s
    )
    geo_rng, task_rng, noise_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3)
    )
    geo = subject_geometry(geo_rng, offset, float(mcp1b_angle_deg))
    amplitudes = grasp_amplitudes(task_rng, float(cmc45_amplitude_deg))
    if not axial:
        amplitudes = {k: 0.0 if k.endswith("_rotation") else v for k, v in amplitudes.items()}
    tau = np.arange(n) / (n - 1)
    angles, pronation = _task_motion(task_rng, tau, amplitudes, posture)

    arm = arm_outputs(tau, pronation, angles)
    captures, frames = _captures(
        geo,
        (angles, task_wrist(tau, pronation), arm),
        rate_hz=rate_hz,
        side="R" if hand == "right" else "L",
        noise=(noise_rng, float(noise_mm)),
        omit_cmc34=omit_cmc34,
        task_source=f"{posture}.csv",
    )

    reference_angles = {
        w: {k: float(v[0]) for k, v in static_angles(w, 1).items()} for w in ("ref1", "ref2")
    }
    params = {
        "seed": int(seed),
        "hand": hand,
        "posture": posture,
        "subject": SUBJECT,
        "omit_cmc34": bool(omit_cmc34),
        "noise_mm": float(noise_mm),
        "duration_s": float(duration_s),
        "rate_hz": float(rate_hz),
        "n_frames": n,
        "static_frames": STATIC_FRAMES,
        "cmc45_amplitude_deg": float(cmc45_amplitude_deg),
        "mcp1b_angle_deg": float(mcp1b_angle_deg),
        "cmc34_offset_mm": [float(v) for v in offset],
        "axial": bool(axial),
        "mirror_plane": "x = 0" if hand == "left" else None,
        "geometry": geometry_record(geo),
        "grasp_amplitudes_deg": amplitudes if posture == "grasp" else {},
    }
    return SimulatedSession(
        ref1=captures["ref1"],
        ref2=captures["ref2"],
        task=captures["task"],
        true_angles=_arm_columns(arm) | angles,
        reference_angles=reference_angles,
        segment_frames=frames,
        hand=hand,
        params=params,
    )


def _check_arguments(
    seed: int,
    hand: str,
    posture: str,
    rate_hz: float,
    noise_mm: float,
    cmc34_offset_mm: float | Sequence[float],
    duration_s: float,
) -> tuple[np.ndarray, int]:
    """Refuse bad arguments of :func:`simulate_session`; the CMC3/CMC4 offset as 3 numbers
    and the number of task frames."""
    if hand not in ("right", "left"):
        raise KinematicsInputError(f"simulate: hand must be 'right' or 'left', got {hand!r}")
    if posture not in ("grasp", "reference"):
        raise KinematicsInputError(
            f"simulate: posture must be 'grasp' or 'reference', got {posture!r}"
        )
    if not (isinstance(seed, int | np.integer) and seed >= 0):
        raise KinematicsInputError(f"simulate: seed must be an integer >= 0, got {seed!r}")
    if not rate_hz > 0 or not noise_mm >= 0:
        raise KinematicsInputError(
            f"simulate: expected rate_hz > 0 and noise_mm >= 0, got {rate_hz!r}, {noise_mm!r}"
        )
    offset = np.array(cmc34_offset_mm, dtype=float)
    offset = np.array([-float(offset), 0.0, 0.0]) if offset.ndim == 0 else offset
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise KinematicsInputError(
            f"simulate: cmc34_offset_mm must be a number or 3 numbers, got {cmc34_offset_mm!r}"
        )
    n = int(round(duration_s * rate_hz))
    if n < 2:
        raise KinematicsInputError(
            f"simulate: the task needs at least 2 frames, got duration_s={duration_s!r} at "
            f"rate_hz={rate_hz!r}"
        )
    return offset, n


def _task_motion(
    rng: np.random.Generator, tau: np.ndarray, amplitudes: dict[str, float], posture: str
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The task's hand angles (degrees) and forearm pronation profile over ``tau`` in [0, 1].

    The timings are drawn from ``rng`` whatever the posture, so a seed gives the same hand.
    """
    timing = timings(rng, amplitudes)
    pronation_timing = timings(rng, ["pronation"])["pronation"]
    angles = zero_angles(tau.size)
    if posture == "grasp":
        for name, a in amplitudes.items():
            angles[name] = a * bump(tau, timing[name])
    return angles, bump(tau, pronation_timing)


def _captures(
    geo: dict[str, Any],
    task: tuple[dict[str, np.ndarray], np.ndarray, dict[str, np.ndarray]],
    *,
    rate_hz: float,
    side: str,
    noise: tuple[np.random.Generator, float],
    omit_cmc34: bool,
    task_source: str,
) -> tuple[dict[str, Capture], dict[str, dict[str, np.ndarray]]]:
    """Ref1, Ref2 and the task as captures, and the true segment frames of each.

    ``task`` is the task's hand angles, forearm path and Upper Limb outputs. Noise is drawn
    for Ref1, then Ref2, then the task. A left hand (``side`` "L") has its markers and frames
    mirrored through the lab plane x = 0, the frames' Z negated to stay proper rotations.
    """
    angles, wrist, outputs = task
    frames, captures = {}, {}
    for which in ("ref1", "ref2"):
        fr, mk = pose(geo, static_angles(which, STATIC_FRAMES), static_wrist(which, STATIC_FRAMES))
        frames[which] = fr
        captures[which] = _capture(f"{which}.csv", mk, rate_hz, side, noise, omit_cmc34)
    fr, mk = pose(geo, angles, wrist)
    frames["task"] = fr
    captures["task"] = _capture(task_source, mk, rate_hz, side, noise, omit_cmc34, outputs)
    if side == "L":
        frames = {c: {k: _MIRROR @ h @ _FLIP_Z for k, h in fr.items()} for c, fr in frames.items()}
    return captures, frames


def _arm_columns(arm: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The 7 arm columns, in .mot order, from the simulated Upper Limb outputs."""
    columns = {
        "shoulder_plane": arm["ShoulderAngles"][:, 0],
        "shoulder_elevation": arm["ShoulderAngles"][:, 1],
        "shoulder_rotation": arm["ShoulderAngles"][:, 2],
        "elbow_flexion": arm["ElbowAngles"][:, 0],
        "pro_sup": arm["ElbowAngles"][:, 1],
        "wrist_flexion": arm["WristAngles"][:, 0],
        "wrist_deviation": arm["WristAngles"][:, 2],
    }
    return {k: columns[k] for k in MOT_ARM_COLUMNS}


def segment_frames_truth(sim: SimulatedSession, capture: str = "task") -> dict[str, np.ndarray]:
    """True lab transforms of every segment, each ``(n_frames, 4, 4)``, millimetres.

    ``capture`` is ``"task"``, ``"ref1"`` or ``"ref2"``. Names: ``wrist``,
    ``metacarpal1..5``, ``proximal1..5``, ``middle2..5``, ``distal1..5``.
    """
    if capture not in sim.segment_frames:
        raise KinematicsInputError(
            f"segment_frames_truth: capture must be one of {sorted(sim.segment_frames)}, "
            f"got {capture!r}"
        )
    return dict(sim.segment_frames[capture])


def write_session(sim: SimulatedSession, out_dir: str | Path) -> dict[str, Path]:
    """Write the session as a lab would hand it over, plus its truth.

    Files: ``ref1.csv``, ``ref2.csv`` and the task (``grasp.csv``, or ``reference.csv`` for
    the reference posture) as Vicon Nexus CSV exports (the task with a Model Outputs
    section), ``<task>_true_angles.csv`` (``frame,time,<angle columns>``, degrees) and
    ``simulation.json`` (the parameters). Returns the paths by role: ``ref1``, ``ref2``,
    ``task``, ``true_angles``, ``params``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "ref1": out / sim.ref1.source,
        "ref2": out / sim.ref2.source,
        "task": out / sim.task.source,
        "true_angles": out / f"{Path(sim.task.source).stem}_true_angles.csv",
        "params": out / "simulation.json",
    }
    for role in ("ref1", "ref2", "task"):
        write_vicon_csv(paths[role], getattr(sim, role))
    names = list(sim.true_angles)
    frames = sim.task.frames
    table = np.column_stack(
        [frames, (frames - frames[0]) / sim.task.rate_hz] + [sim.true_angles[k] for k in names]
    )
    np.savetxt(
        paths["true_angles"],
        table,
        fmt=["%d", "%.6f"] + ["%.12g"] * len(names),
        delimiter=",",
        header=",".join(["frame", "time", *names]),
        comments="",
    )
    paths["params"].write_text(json.dumps(sim.params, indent=2) + "\n")
    return paths
