"""A JSON-ready summary of a capture file, for ``python -m kinematics inspect FILE``."""

from __future__ import annotations

import numpy as np

from kinematics.gaps import gap_stats
from kinematics.io import read_capture
from kinematics.io._common import PathLike

__all__ = ["inspect_file", "missing_runs"]


def missing_runs(values: np.ndarray) -> tuple[int, int]:
    """Frames missing and the longest run of consecutive missing frames.

    Parameters
    ----------
    values : ndarray, shape (n_frames, n_components)
        A frame is missing when any of its components is NaN.

    Returns
    -------
    (int, int)
        ``(missing_frames, longest_gap)``.
    """
    missing, longest = gap_stats(np.isnan(values).any(axis=1)[:, None])
    return int(missing[0]), int(longest[0])


def inspect_file(path: PathLike, *, name: str | None = None) -> dict[str, object]:
    """What a capture file holds, as plain JSON types.

    Parameters
    ----------
    path : str or path-like
        A Vicon Nexus CSV, C3D or TRC file.
    name : str, optional
        File name to use in messages.

    Returns
    -------
    dict
        ``format``, ``rate_hz``, ``first_frame``, ``n_frames``, ``units`` (of the marker
        positions in the file), ``subjects``, ``markers`` (``name``, ``subject``,
        ``missing_frames``, ``longest_gap`` each), ``model_outputs`` (``name``, ``subject``,
        ``units`` each) and ``notes`` (what the reader assumed, e.g. units the file omits).

    Raises
    ------
    KinematicsInputError
        As the readers do.
    """
    capture = read_capture(path, name=name)
    markers = []
    for ch in capture.markers:
        missing, longest = missing_runs(ch.values)
        markers.append(
            {
                "name": ch.name,
                "subject": ch.subject,
                "missing_frames": missing,
                "longest_gap": longest,
            }
        )
    notes = []
    if capture.format == "vicon-csv-legacy":
        notes.append("older Vicon layout without a units line: positions taken as millimetres")
    return {
        "format": capture.format,
        "rate_hz": capture.rate_hz,
        "first_frame": capture.first_frame,
        "n_frames": capture.n_frames,
        "units": capture.units,
        "subjects": capture.subjects,
        "markers": markers,
        "model_outputs": [
            {"name": ch.name, "subject": ch.subject, "units": ch.units}
            for ch in capture.model_outputs
        ],
        "notes": notes,
    }
