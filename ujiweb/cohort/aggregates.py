"""Statistics of groups of trials, with every subject weighing the same.

A subject with ten repetitions would otherwise count ten times as much as one with a single
trial. So within each group the database first averages each subject's values (one row per
subject: their mean, how many trials, their lab), and the group's statistics are then taken
over those subject means: ``mean``, ``sd`` (n - 1), ``median``, ``min``, ``max``. Trials,
subjects and labs are counted among the rows that have a value of the statistic.
"""

from __future__ import annotations

import uuid
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from ujiweb.cohort import columns as cols


@dataclass(frozen=True)
class Aggregate:
    group_by: tuple[str, ...]
    statistic: str
    rows: list[dict]


def aggregate(rows, group_by: tuple[str, ...], statistic: str) -> Aggregate:
    """The group statistics of the rows of :func:`ujiweb.cohort.rows.subject_means`."""
    groups: dict[tuple, list[tuple[float, int, object]]] = defaultdict(list)
    for r in rows:
        key = tuple(r[f"g{i}"] for i in range(len(group_by)))
        groups[key].append((float(r["value"]), int(r["trials"]), r["lab_key"]))
    out = []
    for key in sorted(groups, key=lambda k: tuple((v is None, str(v)) for v in k)):
        members = groups[key]
        values = np.array([m[0] for m in members])
        out.append(
            {
                **{name: _plain(v) for name, v in zip(group_by, key, strict=True)},
                "n_trials": sum(m[1] for m in members),
                "n_subjects": len(members),
                "n_labs": len({m[2] for m in members}),
                "mean": float(values.mean()),
                "sd": float(values.std(ddof=1)) if len(values) > 1 else None,
                "median": float(np.median(values)),
                "min": float(values.min()),
                "max": float(values.max()),
            }
        )
    return Aggregate(group_by, statistic, out)


def _plain(value):
    return str(value) if isinstance(value, uuid.UUID) else value


def columns_of(group_by: tuple[str, ...]) -> tuple[cols.Column, ...]:
    return (*(cols.BY_NAME[g] for g in group_by), *cols.AGGREGATE_STATS)
