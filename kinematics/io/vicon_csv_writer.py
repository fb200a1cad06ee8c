"""Writing a capture as a Vicon Nexus CSV export (the layout :mod:`.vicon_csv` reads).

Model Outputs first, then Trajectories, each with its title, rate, name, component and units
lines; numbers with a fixed number of decimals, gaps as empty cells. The simulator writes its
sessions with it, and tests use it to build files.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kinematics.capture import Capture, Channel
from kinematics.errors import KinematicsInputError
from kinematics.io._common import PathLike
from kinematics.io.fastfmt import iter_table

__all__ = ["write_vicon_csv"]


def write_vicon_csv(
    path: PathLike,
    capture: Capture,
    *,
    decimals: int = 5,
    newline: str = "\r\n",
) -> Path:
    """Write a capture as a Vicon Nexus CSV export: Model Outputs, then Trajectories.

    Parameters
    ----------
    path : str or path-like
        Output file.
    capture : Capture
        Markers (mm) and model outputs, values (n_frames, n_components).
    decimals : int
        Decimals of every value; reading the file back gives the capture rounded to them.
    newline : str
        ``"\\r\\n"`` as Nexus writes on Windows, or ``"\\n"``.

    Returns
    -------
    Path
        The file written.
    """
    sections = [
        (title, chans, unit)
        for title, chans, unit in (
            ("Model Outputs", capture.model_outputs, None),
            ("Trajectories", capture.markers, "mm"),
        )
        if chans
    ]
    if not sections:
        raise KinematicsInputError(
            f"{capture.source}: nothing to write (no markers, no model outputs)"
        )
    frame_cols = [(capture.frames.astype(np.float64), 0), (np.zeros(capture.n_frames), 0)]
    out = Path(path)
    with out.open("wb") as fh:
        for i, (title, chans, unit) in enumerate(sections):
            if i:
                fh.write(newline.encode())  # the blank line between sections
            fh.write(_section_header(title, capture.rate_hz, chans, unit, newline).encode())
            values = np.concatenate([ch.values for ch in chans], axis=1)
            for piece in iter_table([*frame_cols, (values, decimals)], sep=",", newline=newline):
                fh.write(piece)
    return out


def _section_header(
    title: str, rate: float, chans: Sequence[Channel], unit: str | None, newline: str
) -> str:
    names, comps, units = ["", ""], ["Frame", "Sub Frame"], ["", ""]
    for ch in chans:
        k = ch.values.shape[1]
        names += [ch.label] + [""] * (k - 1)
        comps += ["X", "Y", "Z"][:k] if k <= 3 else [f"C{i + 1}" for i in range(k)]
        units += [unit or ch.units.split(",")[0]] * k
    lines = [title, f"{rate:g}", ",".join(names), ",".join(comps), ",".join(units)]
    return newline.join(lines) + newline
