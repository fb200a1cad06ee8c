"""Checks of every frame of a task: segment lengths, exchanges, ghosts, limits, gaps.

:func:`check_task` runs in the worker on the markers the angles are computed from (after
gap filling) and returns per-frame flags, the findings in words and the task's verdict.
Why each threshold has its value is written in ``docs/quality.md``.

- Segment lengths and ghost or jumping markers: :mod:`kinematics.quality.rigid`
  (:data:`LINK_TOLERANCE_MM`).
- Marker exchanges: :mod:`kinematics.quality.exchange` (:data:`EXCHANGE_GAIN_MM`,
  :data:`EXCHANGE_RATIO`, :data:`MIN_RUN_FRAMES`, :data:`PAIR_RADIUS_MM`).
- Angles beyond the physiological limits of the angle dictionary
  (:data:`kinematics.angles.LIMITS`), here.
- Gaps: a marker missing in more than :data:`GAP_WARN_FRACTION` of the frames (warning) or
  :data:`GAP_FAIL_FRACTION` (failure), here.

A finding over frames fails the task when it concerns more than :data:`FAIL_FRACTION` of
them, and warns otherwise (:mod:`kinematics.quality.flags`, which also holds the bits of the
per-frame flag). Everything is vectorised over frames.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from kinematics import angles as dictionary
from kinematics.quality.exchange import (
    EXCHANGE_GAIN_MM,
    EXCHANGE_RATIO,
    MIN_RUN_FRAMES,
    PAIR_RADIUS_MM,
)
from kinematics.quality.flags import (
    FAIL_FRACTION,
    FLAG_BITS,
    FLAG_EXCHANGE,
    FLAG_GHOST,
    FLAG_LIMITS,
    FLAG_SEGMENT_LENGTH,
    level_for,
)
from kinematics.quality.rigid import LINK_TOLERANCE_MM, rigid_checks
from kinematics.quality.verdict import (
    FAIL,
    WARN,
    Finding,
    Verdict,
    describe_ranges,
    frame_ranges,
    runs,
    verdict_of,
)

# The thresholds and flag bits live with their checks; they are named here too, where
# docs/quality.md and the callers look them up.
__all__ = [
    "EXCHANGE_GAIN_MM",
    "EXCHANGE_RATIO",
    "FAIL_FRACTION",
    "FLAG_BITS",
    "FLAG_EXCHANGE",
    "FLAG_GHOST",
    "FLAG_LIMITS",
    "FLAG_SEGMENT_LENGTH",
    "GAP_FAIL_FRACTION",
    "GAP_WARN_FRACTION",
    "LINK_TOLERANCE_MM",
    "MIN_RUN_FRAMES",
    "PAIR_RADIUS_MM",
    "TaskQuality",
    "check_task",
]

GAP_WARN_FRACTION = 0.10
GAP_FAIL_FRACTION = 0.50


@dataclass(frozen=True)
class TaskQuality:
    """The checks of one task.

    Attributes
    ----------
    flags : ndarray of uint8, shape (n_frames,)
        Per frame, the OR of the ``FLAG_*`` bits of what was found there (0: nothing).
    findings : tuple of Finding
    verdict : Verdict
    """

    flags: np.ndarray
    findings: tuple[Finding, ...]
    verdict: Verdict

    def summary(self, frames: np.ndarray) -> dict[str, object]:
        """JSON-ready: verdict, reasons, findings, and the flagged frame ranges by kind."""
        flagged = {
            kind: [list(r) for r in frame_ranges(runs((self.flags & bit) > 0), frames)]
            for kind, bit in FLAG_BITS.items()
        }
        return {
            **self.verdict.as_dict(),
            "findings": [f.as_dict() for f in self.findings],
            "flagged_frames": int(np.count_nonzero(self.flags)),
            "flag_bits": dict(FLAG_BITS),
            "flagged_ranges": flagged,
        }


def _pct(count: int, n: int) -> str:
    return f"{100.0 * count / n:.0f} %" if n else "0 %"


def marker_checks(
    points: Mapping[str, np.ndarray],
    *,
    frames: np.ndarray,
    source: str,
    lengths: Mapping[tuple[str, str], float],
    reference_pose: Mapping[str, np.ndarray],
    derived: Sequence[str] = (),
) -> tuple[list[Finding], np.ndarray]:
    """The checks of :func:`check_task` that read only the markers (segment lengths, ghosts,
    exchanges): their findings and the task's (n_frames,) flag array with their bits set.

    They need no angle, so the pipeline runs them while the task's angles are computed
    (both mostly in compiled kernels and numpy, which release the GIL). Parameters are
    :func:`check_task`'s.
    """
    frames = np.asarray(frames)
    flags = np.zeros(frames.shape[0], dtype=np.uint8)
    return rigid_checks(points, frames, source, lengths, reference_pose, derived, flags), flags


def check_task(
    points: Mapping[str, np.ndarray],
    *,
    frames: np.ndarray,
    source: str,
    lengths: Mapping[tuple[str, str], float],
    reference_pose: Mapping[str, np.ndarray],
    angle_names: Sequence[str] = (),
    angle_values: np.ndarray | None = None,
    missing_frames: Mapping[str, int] | None = None,
    derived: Sequence[str] = (),
    extra: Sequence[Finding] = (),
    marked: tuple[list[Finding], np.ndarray] | None = None,
) -> TaskQuality:
    """Check one task frame by frame (see the module docstring).

    Parameters
    ----------
    points : mapping of str to ndarray, shape (n_frames, 3)
        Canonical markers, mm, NaN where missing. Not modified.
    frames : ndarray of int, shape (n_frames,)
        Frame numbers of the file, for the messages.
    source : str
        File name.
    lengths : mapping of (str, str) to float
        Reference length of every rigid pair (:func:`kinematics.quality.links.reference_lengths`).
    reference_pose : mapping of str to ndarray, shape (3,)
        Markers in the reference posture: which markers are near each other.
    angle_names, angle_values : sequence of str, ndarray of shape (n_frames, k)
        The task's angles (degrees), checked against :data:`kinematics.angles.LIMITS`.
    missing_frames : mapping of str to int
        Frames each marker is missing in the file (before gap filling).
    derived : sequence of str
        Markers computed from others (interpolated CMC3/CMC4): never blamed.
    extra : sequence of Finding
        Findings made elsewhere (before the frame checks), kept first in the verdict.
    marked : tuple of (list of Finding, ndarray), optional
        What :func:`marker_checks` returned for these arguments, when it was run already;
        its flag array becomes the result's.
    """
    frames = np.asarray(frames)
    n = frames.shape[0]
    if marked is None:
        marked = marker_checks(
            points, frames=frames, source=source, lengths=lengths,
            reference_pose=reference_pose, derived=derived,
        )  # fmt: skip
    found, flags = marked
    findings: list[Finding] = [*extra, *found]
    if angle_values is not None and len(angle_names):
        findings += _limit_check(angle_names, angle_values, frames, source, flags)
    findings += _gap_check(missing_frames or {}, n, source)
    return TaskQuality(flags=flags, findings=tuple(findings), verdict=verdict_of(findings))


def _limit_check(
    names: Sequence[str], values: np.ndarray, frames: np.ndarray, source: str, flags: np.ndarray
) -> list[Finding]:
    limited = [(i, dictionary.LIMITS[nm]) for i, nm in enumerate(names) if nm in dictionary.LIMITS]
    if not limited:
        return []
    idx = np.array([i for i, _ in limited])
    lo = np.array([lim[0] for _, lim in limited])
    hi = np.array([lim[1] for _, lim in limited])
    # Column by column: a task's table is stored angle by angle (column-major), so each
    # column is read in place instead of copying the limited columns into a new table.
    union = np.zeros(values.shape[0], dtype=bool)
    per = np.zeros(len(idx), dtype=np.int64)
    with np.errstate(invalid="ignore"):
        for k, i in enumerate(idx):
            column = values[:, i]
            beyond = (column < lo[k]) | (column > hi[k])
            per[k] = np.count_nonzero(beyond)
            union |= beyond
    if not per.any():
        return []
    flags[union] |= FLAG_LIMITS
    order = [k for k in np.argsort(-per) if per[k]]
    listed = "; ".join(
        f"{names[idx[k]]} in {int(per[k])} frames (limits {lo[k]:g} to {hi[k]:g}°)"
        for k in order[:3]
    )
    more = f" and {len(order) - 3} more angles" if len(order) > 3 else ""
    ranges = frame_ranges(runs(union), frames)
    count = int(union.sum())
    return [
        Finding(
            "task.limits",
            level_for(count, len(frames)),
            source,
            f"{source}: angles beyond the physiological range in {describe_ranges(ranges)} "
            f"({count} frames): {listed}{more}. Mislabelled markers or a wrong reference "
            "give such angles.",
            ranges,
        )
    ]


def _gap_check(missing: Mapping[str, int], n: int, source: str) -> list[Finding]:
    out: list[Finding] = []
    for level, low, high in (
        (FAIL, GAP_FAIL_FRACTION, np.inf),
        (WARN, GAP_WARN_FRACTION, GAP_FAIL_FRACTION),
    ):
        hit = [(m, k) for m, k in missing.items() if n and low * n < k <= high * n]
        if not hit:
            continue
        hit.sort(key=lambda mk: -mk[1])
        listed = ", ".join(f"{m} ({_pct(k, n)})" for m, k in hit)
        what = "more than half" if level == FAIL else f"more than {100 * low:.0f} %"
        out.append(
            Finding(
                "task.gaps" if level == WARN else "task.missing",
                level,
                source,
                f"{source}: marker{'s' if len(hit) > 1 else ''} missing in {what} of the "
                f"frames: {listed}. The angles that use "
                f"{'them' if len(hit) > 1 else 'it'} are missing or gap-filled there.",
            )
        )
    return out
