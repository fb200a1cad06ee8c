"""Checks of every frame of a task: segment lengths, exchanges, ghosts, limits, gaps.

:func:`check_task` runs in the worker on the markers the angles are computed from (after
gap filling) and returns per-frame flags, the findings in words and the task's verdict.
Why each threshold has its value is written in ``docs/quality.md``.

- Segment lengths: the distance of every rigid pair (:mod:`kinematics.quality.links`) is
  compared with the references in every frame; a frame where it is off by more than
  :data:`LINK_TOLERANCE_MM` is flagged.
- Ghost or jumping marker: a marker whose every rigid pair is off in a frame (while its
  neighbours agree with each other) is not where the hand puts it: a reflection labelled as
  the marker, or the label jumping to another marker.
- Marker exchange: two markers near each other in the reference posture that fit their
  neighbours clearly better with their labels swapped (the error drops by
  :data:`EXCHANGE_GAIN_MM` and to at most :data:`EXCHANGE_RATIO` of itself), over at least
  :data:`MIN_RUN_FRAMES` frames in a row.
- Angles beyond the physiological limits of the angle dictionary
  (:data:`kinematics.angles.LIMITS`).
- Gaps: a marker missing in more than :data:`GAP_WARN_FRACTION` of the frames (warning) or
  :data:`GAP_FAIL_FRACTION` (failure).

A finding over frames fails the task when it concerns more than :data:`FAIL_FRACTION` of
them, and warns otherwise. Everything is vectorised over frames.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from kinematics import angles as dictionary
from kinematics.quality.links import describe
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

LINK_TOLERANCE_MM = 8.0
EXCHANGE_GAIN_MM = 8.0
EXCHANGE_RATIO = 0.5
#: Only markers this close in the reference posture are tested as exchanged pairs, mm.
PAIR_RADIUS_MM = 60.0
MIN_RUN_FRAMES = 3
FAIL_FRACTION = 0.05
GAP_WARN_FRACTION = 0.10
GAP_FAIL_FRACTION = 0.50

#: Bits of the per-frame flag (the ``quality_flag`` column of the angle CSV).
FLAG_SEGMENT_LENGTH = 1
FLAG_EXCHANGE = 2
FLAG_GHOST = 4
FLAG_LIMITS = 8
FLAG_BITS: dict[str, int] = {
    "segment_length": FLAG_SEGMENT_LENGTH,
    "exchange": FLAG_EXCHANGE,
    "ghost": FLAG_GHOST,
    "limits": FLAG_LIMITS,
}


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


def _level(n_flagged: int, n: int) -> str:
    return FAIL if n and n_flagged > FAIL_FRACTION * n else WARN


def _pct(count: int, n: int) -> str:
    return f"{100.0 * count / n:.0f} %" if n else "0 %"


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
    """
    frames = np.asarray(frames)
    n = frames.shape[0]
    flags = np.zeros(n, dtype=np.uint8)
    findings: list[Finding] = list(extra)
    findings += _rigid_checks(points, frames, source, lengths, reference_pose, derived, flags)
    if angle_values is not None and len(angle_names):
        findings += _limit_check(angle_names, angle_values, frames, source, flags)
    findings += _gap_check(missing_frames or {}, n, source)
    return TaskQuality(flags=flags, findings=tuple(findings), verdict=verdict_of(findings))


def _rigid_checks(
    points: Mapping[str, np.ndarray],
    frames: np.ndarray,
    source: str,
    lengths: Mapping[tuple[str, str], float],
    reference_pose: Mapping[str, np.ndarray],
    derived: Sequence[str],
    flags: np.ndarray,
) -> list[Finding]:
    n = frames.shape[0]
    pairs = [(a, b, ln) for (a, b), ln in lengths.items() if a in points and b in points]
    if not pairs or n == 0:
        return []
    names = sorted({m for a, b, _ in pairs for m in (a, b)})
    col = {m: i for i, m in enumerate(names)}
    # Contiguous copies: the pipeline's markers are strided views of one (n, m, 3) array,
    # and differences of strided views cost twice the copy.
    pts = [np.ascontiguousarray(points[m], dtype=np.float64) for m in names]  # each (n, 3)
    li = np.array([col[a] for a, _, _ in pairs])
    lj = np.array([col[b] for _, b, _ in pairs])
    # Laid out pair by pair and marker by marker (rows of n frames), so that every step
    # below reads and writes contiguous rows.
    err = np.empty((len(pairs), n))  # (k, n): |distance - reference length|, NaN if missing
    for k, (a, b, ln) in enumerate(pairs):  # each distance once, over all frames
        d = pts[col[a]] - pts[col[b]]
        err[k] = np.abs(np.sqrt(np.einsum("ni,ni->n", d, d)) - ln)
    valid = np.isfinite(err)
    bad = valid & (err > LINK_TOLERANCE_MM)
    own: list[list[int]] = [[] for _ in names]  # the pairs of each marker
    for k in range(len(pairs)):
        own[li[k]].append(k)
        own[lj[k]].append(k)
    n_valid = np.zeros((len(names), n), dtype=np.int16)  # (m, n) counts of pairs
    n_bad = np.zeros((len(names), n), dtype=np.int16)
    for i, ks in enumerate(own):
        for k in ks:
            n_valid[i] += valid[k]
            n_bad[i] += bad[k]
    all_bad = (n_valid >= 1) & (n_bad == n_valid)
    # A marker with one rigid pair is blamed only when its partner is not itself to blame.
    primary = all_bad & (n_valid >= 2)
    partner = np.full(len(names), -1)
    for k in range(len(pairs)):
        partner[li[k]], partner[lj[k]] = lj[k], li[k]
    single_idx = np.array([i for i, ks in enumerate(own) if len(ks) == 1], dtype=np.intp)
    suspect = primary.copy()
    if single_idx.size:
        single = (n_valid[single_idx] == 1) & all_bad[single_idx]
        suspect[single_idx] |= single & ~primary[partner[single_idx]]
    for m in derived:
        if m in col:
            suspect[col[m]] = False

    exchanged = np.zeros((len(names), n), dtype=bool)
    findings = _exchanges(pts, err, pairs, col, reference_pose, derived, frames, source)
    for _finding, (ia, ib, mask) in findings:
        exchanged[ia] |= mask
        exchanged[ib] |= mask
    out = [f for f, _ in findings]
    if findings:
        flags[exchanged.any(axis=0)] |= FLAG_EXCHANGE
    ghost = suspect & ~exchanged
    ghost_any = ghost.any(axis=1)
    if ghost_any.any():
        flags[ghost.any(axis=0)] |= FLAG_GHOST
    bad_frames = bad.any(axis=0)
    if bad_frames.any():
        flags[bad_frames] |= FLAG_SEGMENT_LENGTH
    for i in np.flatnonzero(ghost_any).tolist():
        r = runs(ghost[i])
        count = int(np.count_nonzero(ghost[i]))
        ranges = frame_ranges(r, frames)
        off = max(
            float(np.max(row, where=np.isfinite(row), initial=0.0))
            for row in (err[k][ghost[i]] for k in own[i])
        )
        out.append(
            Finding(
                "task.ghost",
                _level(count, n),
                source,
                f"{source}: marker {names[i]} leaves its place on the hand in "
                f"{describe_ranges(ranges)} ({count} frames, up to {off:.0f} mm from where its "
                "neighbours "
                "put it): a ghost marker or a jumping label. Check its labelling in those "
                "frames.",
                ranges,
            )
        )
    if not bad_frames.any():
        return out
    # Segment lengths off where no marker was blamed (skin, or a marker slightly off).
    blamed = ghost | exchanged
    other = bad & ~(blamed[li] | blamed[lj])
    per_link = np.count_nonzero(other, axis=1)
    if per_link.any():
        order = np.argsort(-per_link)[: int(np.count_nonzero(per_link))]
        union = other.any(axis=0)
        ranges = frame_ranges(runs(union), frames)
        count = int(np.count_nonzero(union))
        worst = "; ".join(
            f"{describe(pairs[k][0], pairs[k][1])} by up to {float(err[k][other[k]].max()):.0f} mm"
            for k in order[:3]
        )
        out.append(
            Finding(
                "task.segment_length",
                _level(count, n),
                source,
                f"{source}: segment lengths differ from the references by more than "
                f"{LINK_TOLERANCE_MM:g} mm in {describe_ranges(ranges)} ({count} frames): "
                f"{worst}. A marker may have come loose or be mislabelled there.",
                ranges,
            )
        )
    return out


def _swap_cost(
    x: np.ndarray, pts: Sequence[np.ndarray], where: np.ndarray, partners: list[tuple[int, float]]
) -> np.ndarray:
    """Summed length errors of positions ``x`` (f, 3) to ``partners`` in frames ``where``."""
    total = np.zeros(x.shape[0])
    for j, ln in partners:
        d = x - pts[j][where]
        total += np.abs(np.sqrt(np.einsum("ni,ni->n", d, d)) - ln)
    return total


def _kept_cost(err: np.ndarray, rows: list[int], where: np.ndarray) -> np.ndarray:
    """:func:`_swap_cost` of the markers where they are, from their rows of ``err``.

    The same sums in the same order, so the same numbers, without measuring a distance again.
    """
    total = np.zeros(where.shape[0])
    for k in rows:
        total += err[k, where]
    return total


def _exchanges(
    pts: Sequence[np.ndarray],
    err: np.ndarray,
    pairs: Sequence[tuple[str, str, float]],
    col: Mapping[str, int],
    reference_pose: Mapping[str, np.ndarray],
    derived: Sequence[str],
    frames: np.ndarray,
    source: str,
) -> list[tuple[Finding, tuple[int, int, np.ndarray]]]:
    """Exchanged marker pairs, each with (index a, index b, its (n,) frame mask).

    ``err`` is (pairs, frames): each rigid pair's length error, NaN where it is missing.
    """
    n = err.shape[1]
    names = sorted(col, key=col.__getitem__)
    partners: dict[int, list[tuple[int, float, int]]] = {i: [] for i in range(len(names))}
    for k, (a, b, ln) in enumerate(pairs):
        partners[col[a]].append((col[b], ln, k))
        partners[col[b]].append((col[a], ln, k))
    # Summed pair errors of each marker: an upper bound of what a swap can gain, to skip the
    # frames that cannot gain enough (the bound is widened by far more than its rounding).
    finite = np.where(np.isnan(err), 0.0, err)
    load = np.zeros((len(names), n))
    for i, ps in partners.items():
        for _j, _ln, k in ps:
            load[i] += finite[k]
    gate = EXCHANGE_GAIN_MM * (1.0 - 1e-9)
    candidates = [
        (col[a], col[b])
        for ia, a in enumerate(names)
        for b in names[ia + 1 :]
        if a in reference_pose
        and b in reference_pose
        and a not in derived
        and b not in derived
        and np.linalg.norm(np.asarray(reference_pose[a]) - np.asarray(reference_pose[b]))
        < PAIR_RADIUS_MM
    ]
    out = []
    for ia, ib in candidates:
        pa = [(j, ln) for j, ln, _k in partners[ia] if j != ib]
        pb = [(j, ln) for j, ln, _k in partners[ib] if j != ia]
        if not pa or not pb:
            continue
        where = np.flatnonzero(load[ia] + load[ib] > gate)
        if where.size < MIN_RUN_FRAMES:
            continue
        rows = [k for j, _ln, k in partners[ia] if j != ib] + [
            k for j, _ln, k in partners[ib] if j != ia
        ]
        kept = _kept_cost(err, rows[: len(pa)], where) + _kept_cost(err, rows[len(pa) :], where)
        # The swapped cost is never negative: only frames kept above the gain can gain it.
        where = where[kept > EXCHANGE_GAIN_MM]
        if where.size < MIN_RUN_FRAMES:
            continue
        kept = kept[kept > EXCHANGE_GAIN_MM]
        a_pts, b_pts = pts[ia][where], pts[ib][where]
        swapped = _swap_cost(b_pts, pts, where, pa) + _swap_cost(a_pts, pts, where, pb)
        hit = (kept - swapped > EXCHANGE_GAIN_MM) & (swapped < EXCHANGE_RATIO * kept)
        if np.count_nonzero(hit) < MIN_RUN_FRAMES:
            continue
        mask = np.zeros(n, dtype=bool)
        mask[where[hit]] = True
        r = runs(mask, MIN_RUN_FRAMES)
        if not r:
            continue
        mask[:] = False
        for start, stop in r:
            mask[start:stop] = True
        count = int(mask.sum())
        ranges = frame_ranges(r, frames)
        finding = Finding(
            "task.exchange",
            _level(count, n),
            source,
            f"{source}: markers {names[ia]} and {names[ib]} are exchanged in "
            f"{describe_ranges(ranges)} ({count} frames): each sits where the other belongs. "
            "Swap their labels back in those frames and export the task again.",
            ranges,
        )
        out.append((finding, (ia, ib, mask)))
    return out


def _limit_check(
    names: Sequence[str], values: np.ndarray, frames: np.ndarray, source: str, flags: np.ndarray
) -> list[Finding]:
    limited = [(i, dictionary.LIMITS[nm]) for i, nm in enumerate(names) if nm in dictionary.LIMITS]
    if not limited:
        return []
    idx = np.array([i for i, _ in limited])
    lo = np.array([lim[0] for _, lim in limited])
    hi = np.array([lim[1] for _, lim in limited])
    v = values[:, idx]
    with np.errstate(invalid="ignore"):
        beyond = (v < lo) | (v > hi)
    if not beyond.any():
        return []
    union = np.asarray(beyond.any(axis=1), dtype=bool)
    flags[union] |= FLAG_LIMITS
    per = beyond.sum(axis=0)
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
            _level(count, len(frames)),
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
