"""Findings and the verdict they add up to.

A :class:`Finding` is one problem of one file: a stable ``code`` (for programs), a level
(``warn`` or ``fail``), the file and a sentence for a person. A :class:`Verdict` is the
worst level of its findings (``pass`` when there are none) and their sentences, in order.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

PASS, WARN, FAIL = "pass", "warn", "fail"
LEVELS: tuple[str, ...] = (PASS, WARN, FAIL)


@dataclass(frozen=True)
class Finding:
    """One problem found in one file.

    Attributes
    ----------
    code : str
        Stable key, e.g. ``"reference.moving"`` or ``"task.exchange"`` (see docs/quality.md).
    level : str
        ``"warn"`` or ``"fail"``.
    source : str
        File name.
    message : str
        One or two sentences a lab member can act on, naming the file, the marker and the
        frames.
    frames : tuple of (int, int)
        Inclusive ranges of frame numbers (as in the file) the finding concerns, if any.
    """

    code: str
    level: str
    source: str
    message: str
    frames: tuple[tuple[int, int], ...] = field(default=())

    def as_dict(self) -> dict[str, object]:
        return {
            "code": self.code,
            "level": self.level,
            "source": self.source,
            "message": self.message,
            "frames": [list(r) for r in self.frames],
        }


@dataclass(frozen=True)
class Verdict:
    """``pass``, ``warn`` or ``fail``, with the reasons in order of the findings."""

    level: str
    reasons: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, object]:
        return {"verdict": self.level, "reasons": list(self.reasons)}


def worst(levels: Iterable[str]) -> str:
    """The worst of ``levels`` (``pass`` for none)."""
    return max(levels, key=LEVELS.index, default=PASS)


def verdict_of(findings: Sequence[Finding]) -> Verdict:
    """The verdict of a list of findings."""
    return Verdict(worst(f.level for f in findings), tuple(f.message for f in findings))


def runs(mask: np.ndarray, min_length: int = 1) -> list[tuple[int, int]]:
    """Runs of True in a (n,) boolean mask as (start, stop) index pairs, stop exclusive.

    Runs shorter than ``min_length`` are left out.
    """
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return []
    edges = np.diff(np.concatenate(([0], m.view(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    keep = (stops - starts) >= min_length
    return list(zip(starts[keep].tolist(), stops[keep].tolist(), strict=True))


def frame_ranges(
    index_runs: Sequence[tuple[int, int]], frames: np.ndarray
) -> tuple[tuple[int, int], ...]:
    """Index runs (stop exclusive) as inclusive ranges of the file's frame numbers."""
    return tuple((int(frames[a]), int(frames[b - 1])) for a, b in index_runs)


def describe_ranges(ranges: Sequence[tuple[int, int]], limit: int = 3) -> str:
    """``"frames 120-180"``, ``"frames 12-14, 40-45 and 2 more runs"``."""
    parts = [f"{a}" if a == b else f"{a}–{b}" for a, b in ranges[:limit]]
    more = len(ranges) - limit
    if more > 0:
        text = ", ".join(parts) + f" and {more} more run{'s' if more > 1 else ''}"
    elif len(parts) > 1:
        text = ", ".join(parts[:-1]) + " and " + parts[-1]
    else:
        text = parts[0] if parts else ""
    single = len(ranges) == 1 and ranges[0][0] == ranges[0][1]
    return ("frame " if single else "frames ") + text
