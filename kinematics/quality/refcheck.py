"""Checks of the static references, and of tasks that are really references.

They run before processing (the upload refuses what they find) and again in the worker
(the run's verdict keeps them). Inputs are the canonical markers of each capture, each
``(n_frames, 3)`` in millimetres, after CMC3/CMC4 interpolation; never modified. Why each
threshold has its value is written in ``docs/quality.md``.

- A reference must be still: a marker straying more than :data:`STILL_MM` from its median
  position is refused, naming the file, the marker and how far it moved; a capture whose
  markers travel more than :data:`TASK_LIKE_MM` is called a task capture.
- Ref1 must be the flat hand: every finger joint bent at most :data:`FLAT_BEND_DEG`.
- Ref1 and Ref2 swapped: Ref1's fingers clearly more bent than Ref2's *and* Ref1's thumb
  more curled than Ref2's (:data:`SWAP_BEND_DEG`, :data:`SWAP_CURL_DEG`).
- A task in which no marker moves more than :data:`STILL_MM` is a static capture; when its
  finger posture matches one of the references it is named.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from kinematics.quality.posture import (
    FINGER_NAMES,
    finger_bends,
    marker_motion,
    median_pose,
    thumb_curl,
)
from kinematics.quality.verdict import FAIL, Finding

#: A reference marker may stray this far from its median position (95th percentile), mm.
STILL_MM = 5.0
#: Markers travelling this far make a capture a task, not a shaky reference, mm.
TASK_LIKE_MM = 50.0
#: Largest bend of a finger joint in the flat hand (Ref1), degrees.
FLAT_BEND_DEG = 30.0
#: Ref1's finger joints must be this much more bent than Ref2's, on average, to call a swap.
SWAP_BEND_DEG = 5.0
#: ... and Ref1's thumb this much more curled than Ref2's, degrees.
SWAP_CURL_DEG = 5.0
#: Frames (evenly spaced) a task's motion is estimated from.
TASK_SAMPLE_FRAMES = 2000
#: A static task whose finger bends are within this of a reference's (RMS) is named after it.
SAME_POSTURE_DEG = 5.0

Points = Mapping[str, np.ndarray]


def _moved(points: Points, role: str, source: str) -> Finding | None:
    motion = marker_motion(points)
    if not motion:
        return None
    far = sorted((m for m, v in motion.items() if v > STILL_MM), key=lambda m: -motion[m])
    if not far:
        return None
    top = far[0]
    if motion[top] > TASK_LIKE_MM:
        return Finding(
            "reference.task_like",
            FAIL,
            source,
            f"{source}: {role} looks like a task capture, not a static reference: its markers "
            f"travel up to {motion[top]:.0f} mm ({top}), where a reference allows "
            f"{STILL_MM:g} mm. Was a task uploaded as {role}?",
        )
    others = f" (and {len(far) - 1} other markers more than {STILL_MM:g} mm)" if far[1:] else ""
    return Finding(
        "reference.moving",
        FAIL,
        source,
        f"{source}: {role} marker {top} moved {motion[top]:.1f} mm during the capture{others}; "
        f"a static reference allows {STILL_MM:g} mm. Record {role} again with the hand held "
        "still.",
    )


def _bend_text(bends: Mapping[str, float]) -> str:
    worst = sorted(bends, key=lambda j: -bends[j])[:3]
    return ", ".join(f"{j} ({FINGER_NAMES[int(j[-1])]}) {bends[j]:.0f}°" for j in worst)


def check_references(
    ref1: Points, ref2: Points, *, ref1_source: str, ref2_source: str
) -> list[Finding]:
    """Every problem of the two references (see the module docstring); [] when they are fine.

    Parameters
    ----------
    ref1, ref2 : mapping of str to ndarray, shape (n_frames, 3)
        Canonical markers of Ref1 and Ref2, mm, NaN where missing.
    ref1_source, ref2_source : str
        File names, for the messages.
    """
    findings: list[Finding] = []
    moving = {
        role: _moved(points, role, source)
        for role, points, source in (("Ref1", ref1, ref1_source), ("Ref2", ref2, ref2_source))
    }
    findings += [f for f in moving.values() if f is not None]
    if any(moving.values()):
        # A moving capture has no posture to judge: say only that it moves.
        return findings
    pose1, pose2 = median_pose(ref1), median_pose(ref2)
    if pose1.keys() == pose2.keys() and all(np.array_equal(pose1[k], pose2[k]) for k in pose1):
        return [
            Finding(
                "reference.same",
                FAIL,
                ref2_source,
                f"{ref1_source} and {ref2_source} hold the same capture; Ref1 is the flat hand "
                "and Ref2 the thumb curled in one plane: upload each.",
            )
        ]
    bends1 = {j: float(v) for j, v in finger_bends(pose1).items()}
    bends2 = {j: float(v) for j, v in finger_bends(pose2).items()}
    common = [j for j in bends1 if j in bends2]
    curl1, curl2 = float(thumb_curl(pose1)), float(thumb_curl(pose2))
    more_bent = bool(common) and (np.mean([bends1[j] - bends2[j] for j in common]) > SWAP_BEND_DEG)
    if more_bent and curl1 - curl2 > SWAP_CURL_DEG:
        return [
            Finding(
                "reference.swapped",
                FAIL,
                ref1_source,
                f"Ref1 ({ref1_source}) looks like the thumb posture and Ref2 ({ref2_source}) "
                f"like the flat hand: were they swapped? (Ref1's fingers are more bent than "
                f"Ref2's, and its thumb is curled {curl1:.0f}° against {curl2:.0f}° in Ref2.)",
            )
        ]
    bent = {j: v for j, v in bends1.items() if v > FLAT_BEND_DEG}
    if bent:
        findings.append(
            Finding(
                "reference.not_flat",
                FAIL,
                ref1_source,
                f"{ref1_source}: Ref1 should be the flat hand, fingers extended, but "
                f"{len(bent)} finger joint{'s are' if len(bent) > 1 else ' is'} bent more than "
                f"{FLAT_BEND_DEG:g}°: {_bend_text(bent)}. Record Ref1 again with the hand flat "
                "on the table.",
            )
        )
    return findings


def check_task_moves(
    points: Points, *, source: str, references: Mapping[str, Points] | None = None
) -> list[Finding]:
    """A task in which nothing moves: a static capture uploaded as a task.

    Parameters
    ----------
    points : mapping of str to ndarray, shape (n_frames, 3)
        Canonical markers of the task.
    references : mapping of str to mapping, optional
        ``{"Ref1": pose, "Ref2": pose}`` (each marker ``(3,)``): a matching finger posture
        names the reference the task looks like.
    """
    n = min((np.shape(p)[0] for p in points.values()), default=0)
    # A statistic of the whole capture: evenly spaced frames estimate it as well, and a long
    # task is not sorted marker by marker for it.
    step = max(1, -(-n // TASK_SAMPLE_FRAMES))
    motion = marker_motion({k: np.asarray(p)[::step] for k, p in points.items()})
    if not motion or max(motion.values()) > STILL_MM:
        return []
    like = "a static reference"
    if references:
        bends = finger_bends(median_pose(points))
        for role, pose in references.items():
            ref = finger_bends(pose)
            common = [j for j in bends if j in ref]
            if common:
                rms = float(np.sqrt(np.mean([(bends[j] - ref[j]) ** 2 for j in common])))
                if rms < SAME_POSTURE_DEG:
                    like = f"{role} (same finger posture)"
                    break
    return [
        Finding(
            "task.static",
            FAIL,
            source,
            f"{source}: no marker of this task moves more than {max(motion.values()):.1f} mm: "
            f"it looks like {like}, not a task. Was a reference uploaded as a task?",
        )
    ]
