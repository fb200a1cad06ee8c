"""Time-normalised curves of a trial result's angles, and the whole-capture ones it stores.

A curve samples an angle at ``points`` instants from frame number ``start`` to ``end``:
instant ``k`` lies at frame position ``start + k / (points - 1) * (end - start)``; its value
is the linear interpolation of the two captured frames around it, and missing (NaN) when one
of them is, so nothing is invented across a gap (:func:`resample`).

Cohort curves over whole captures (from the first to the last frame, ``POINTS`` instants)
would otherwise open every result's angle archive. So each result stores them, one
:class:`~ujiweb.processing.models.ResultCurve` row per angle, computed from its archive by
the same :func:`resample`: the worker when the run finishes, or the first curves request
that needs those of a result stored before (:func:`whole_capture_curves`). Curves between
events are computed from the archive each time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from django.core.files.storage import default_storage
from django.db import transaction

from ujiweb.processing import formats
from ujiweb.processing.models import ResultCurve, TrialResult

#: Instants of the stored whole-capture curves (the cohort curves' default).
POINTS = 101
_DTYPE = np.dtype("<f8")


def resample(frames: np.ndarray, values: np.ndarray, start: float, end: float, points: int):
    """``values`` (n_frames, k) at ``points`` instants from frame number ``start`` to ``end``
    -> (points, k), NaN where a neighbouring frame is missing."""
    first = int(frames[0])
    position = np.linspace(start - first, end - first, points)
    n = values.shape[0]
    lo = np.clip(np.floor(position).astype(np.int64), 0, n - 1)
    hi = np.minimum(lo + 1, n - 1)
    w = (position - lo)[:, None]
    below, above = values[lo], values[hi]
    mixed = below * (1.0 - w) + above * w
    # On a frame exactly, its own value: the neighbour's weight is 0, even if it is NaN.
    return np.where(w == 0.0, below, mixed)


def archive_curves(archive: bytes, points: int = POINTS) -> tuple[tuple[str, ...], np.ndarray]:
    """The angle names of an angle archive and their curves over the whole capture,
    (points, k); all NaN for a capture of no frame."""
    names, frames, table = formats.read_angle_values(archive)
    if table.shape[0] == 0:
        return names, np.full((points, len(names)), np.nan)
    frames = np.asarray(frames)
    return names, resample(frames, table, int(frames[0]), int(frames[-1]), points)


def curve_rows(result_id: int, names: Sequence[str], curves: np.ndarray) -> list[ResultCurve]:
    """The ResultCurve rows of one result's curves (points, k)."""
    return [
        ResultCurve(
            trial_result_id=result_id,
            angle=name,
            values=np.ascontiguousarray(curves[:, j], dtype=_DTYPE).tobytes(),
        )
        for j, name in enumerate(names)
    ]


def _store(found: Mapping[int, tuple[tuple[str, ...], np.ndarray]], points: int) -> None:
    with transaction.atomic():
        # Curves of another number of instants (an earlier POINTS) make way.
        ResultCurve.objects.filter(trial_result_id__in=list(found)).delete()
        ResultCurve.objects.bulk_create(
            [
                row
                for rid, (names, curves) in found.items()
                for row in curve_rows(rid, names, curves)
            ],
            ignore_conflicts=True,  # a concurrent request stored the same curves
        )
        TrialResult.objects.filter(pk__in=list(found)).update(curve_points=points)


def whole_capture_curves(
    results: Sequence[tuple[int, str]], names: Sequence[str]
) -> dict[int, np.ndarray]:
    """Result id -> its curves (POINTS, len(names)) over the whole capture, of the
    ``results`` ((id, angle archive's storage name)); an angle the result lacks is all NaN.

    Read from the stored curves in one query; those of results stored before curves were
    (no ``curve_points``) are computed from their archives and stored first."""
    ids = [rid for rid, _ in results]
    ready = set(
        TrialResult.objects.filter(pk__in=ids, curve_points=POINTS).values_list("pk", flat=True)
    )
    missing = {rid: archive_curves(_read(name)) for rid, name in results if rid not in ready}
    if missing:
        _store(missing, POINTS)
    column = {name: j for j, name in enumerate(names)}
    out = {rid: np.full((POINTS, len(names)), np.nan) for rid in ids}
    stored = ResultCurve.objects.filter(
        trial_result_id__in=[rid for rid in ids if rid in ready], angle__in=list(names)
    ).values_list("trial_result_id", "angle", "values")
    for rid, angle, values in stored:
        out[rid][:, column[angle]] = np.frombuffer(values, dtype=_DTYPE)
    for rid, (have, curves) in missing.items():
        for j, name in enumerate(have):
            if name in column:
                out[rid][:, column[name]] = curves[:, j]
    return out


def _read(storage_name: str) -> bytes:
    with default_storage.open(storage_name, "rb") as fh:
        return fh.read()
