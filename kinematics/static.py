"""Static captures (Ref1, Ref2) reduced to one pose.

The pose of a marker is its per-coordinate median over the frames where the marker is
present (all three coordinates valid). Its *spread* is the root-mean-square distance of those
samples from the median position, in mm: how much the marker moved, or jittered, while the
subject held the posture. QC warns when a spread exceeds :data:`SPREAD_WARN_MM` or a marker
is present in fewer than :data:`PRESENCE_WARN` of the frames.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from kinematics.errors import KinematicsInputError

SPREAD_WARN_MM = 2.0
PRESENCE_WARN = 0.5


@dataclass(frozen=True)
class StaticPose:
    """One static capture reduced to one position per marker.

    Attributes
    ----------
    pose : dict of str to ndarray, shape (3,)
        Median position in mm of every marker present in at least one frame.
    spread_mm : dict of str to float
        RMS distance of the marker's samples from its median position, mm (markers of
        ``pose`` only).
    present_fraction : dict of str to float
        Fraction of the frames where the marker is present (every marker given, 0.0 for
        one absent throughout, which is then left out of ``pose``).
    n_frames : int
        Frames of the capture.
    source : str
        File name.
    role : str
        ``"Ref1"`` or ``"Ref2"``.
    """

    pose: dict[str, np.ndarray]
    spread_mm: dict[str, float]
    present_fraction: dict[str, float]
    n_frames: int
    source: str = ""
    role: str = ""
    warnings: tuple[str, ...] = field(default=())

    def qc(self) -> dict[str, object]:
        """JSON-ready summary: per marker spread and presence, and warnings."""
        markers: dict[str, dict[str, float | None]] = {
            name: {
                "spread_mm": round(self.spread_mm[name], 4) if name in self.spread_mm else None,
                "present_fraction": round(frac, 4),
            }
            for name, frac in self.present_fraction.items()
        }
        return {
            "source": self.source,
            "role": self.role,
            "n_frames": self.n_frames,
            "markers": markers,
            "warnings": list(self.warnings),
        }


def reduce_static(
    points: Mapping[str, np.ndarray],
    *,
    source: str,
    role: str,
    required: Sequence[str],
) -> StaticPose:
    """Reduce a static capture to one pose by per-coordinate medians.

    Parameters
    ----------
    points : dict of str to ndarray, shape (n_frames, 3)
        Canonical markers, mm, NaN where missing. Not modified.
    source : str
        File name, for messages.
    role : str
        ``"Ref1"`` or ``"Ref2"``, for messages.
    required : sequence of str
        Markers the reference must have in at least one frame.

    Returns
    -------
    StaticPose

    Raises
    ------
    KinematicsInputError
        A required marker absent in every frame, or arrays not all (n_frames, 3).
    """
    names = list(points)
    arrays = [np.asarray(points[n], dtype=np.float64) for n in names]
    n_frames = arrays[0].shape[0] if arrays else 0
    for name, arr in zip(names, arrays, strict=True):
        if arr.ndim != 2 or arr.shape != (n_frames, 3):
            raise KinematicsInputError(
                f"{source}: {role} marker {name} has positions of shape {arr.shape}; "
                f"expected ({n_frames}, 3) like the other markers"
            )
    stack = np.stack(arrays, axis=1) if arrays else np.empty((0, 0, 3))  # (n, m, 3), a copy
    present = ~np.isnan(stack).any(axis=-1)  # (n, m)
    stack[~present] = np.nan
    count = present.sum(axis=0)
    fraction = count / n_frames if n_frames else np.zeros(len(names))

    absent = [n for n, c in zip(names, count, strict=True) if c == 0]
    lacking = [n for n in required if n not in points or n in absent]
    if lacking:
        first = lacking[0]
        found = "it absent in every frame" if first in points else "no such marker"
        more = f" (and {', '.join(lacking[1:])})" if len(lacking) > 1 else ""
        raise KinematicsInputError(
            f"{source}: {role} lacks marker {first}{more}; expected every required marker "
            f"in at least one frame, found {found}"
        )

    with warnings.catch_warnings():
        # Markers absent throughout give all-NaN columns; they are left out below.
        warnings.simplefilter("ignore", RuntimeWarning)
        median = np.nanmedian(stack, axis=0)  # (m, 3)
        dist2 = np.sum((stack - median) ** 2, axis=-1)  # (n, m), NaN where absent
        spread = np.sqrt(np.nanmean(dist2, axis=0))  # (m,)

    pose: dict[str, np.ndarray] = {}
    spread_mm: dict[str, float] = {}
    notes: list[str] = []
    for i, name in enumerate(names):
        if count[i] == 0:
            notes.append(f"{source}: {role} marker {name} is absent in every frame; left out")
            continue
        pose[name] = median[i].copy()
        spread_mm[name] = float(spread[i])
        if spread[i] > SPREAD_WARN_MM:
            notes.append(
                f"{source}: {role} marker {name} moves {spread[i]:.2f} mm RMS about its median "
                f"(expected at most {SPREAD_WARN_MM:g} mm in a static posture)"
            )
        if fraction[i] < PRESENCE_WARN:
            notes.append(
                f"{source}: {role} marker {name} is present in {100 * fraction[i]:.0f}% of "
                f"the frames (expected at least {100 * PRESENCE_WARN:.0f}%)"
            )
    return StaticPose(
        pose=pose,
        spread_mm=spread_mm,
        present_fraction={n: float(f) for n, f in zip(names, fraction, strict=True)},
        n_frames=int(n_frames),
        source=source,
        role=role,
        warnings=tuple(notes),
    )


def as_frames(pose: Mapping[str, np.ndarray], n: int = 1) -> dict[str, np.ndarray]:
    """A pose as an ``n``-frame capture: each (3,) position repeated to shape (n, 3)."""
    if n < 1:
        raise KinematicsInputError(f"as_frames: expected n >= 1 frames; found {n}")
    return {
        name: np.tile(np.asarray(p, dtype=np.float64).reshape(1, 3), (n, 1))
        for name, p in pose.items()
    }
