"""A JSON-ready summary of a capture file, for ``python -m kinematics inspect FILE``."""

from __future__ import annotations

import numpy as np

from kinematics.gaps import gap_stats
from kinematics.io import read_untrusted
from kinematics.io._common import PathLike
from kinematics.io.c3d_layout import read_layout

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
        ``units`` each), ``notes`` (what the reader assumed, e.g. units the file omits) and,
        for a C3D file, ``writer``: the processor type of the machine that wrote it and what
        its ``MANUFACTURER`` group says (``company``, ``software``, ``version``; ``""``
        where the file does not say).

    Raises
    ------
    KinematicsInputError
        As the readers do.
    """
    capture = read_untrusted(path, name=name)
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
    summary: dict[str, object] = {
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
    if capture.format == "c3d":
        summary["writer"] = _writer(path, name)
    return summary


def _writer(path: PathLike, name: str | None) -> dict[str, str]:
    layout = read_layout(path, name=name)
    return {
        "processor": layout.processor,
        "company": layout.text("MANUFACTURER", "COMPANY"),
        "software": layout.text("MANUFACTURER", "SOFTWARE"),
        "version": layout.text("MANUFACTURER", "VERSION_LABEL")
        or layout.text("MANUFACTURER", "SOFTWARE_VERSION"),
    }
