"""The binary format of the trial page's data responses, and the arrays that go into it.

The trial page draws up to 39 angle curves and a few dozen marker trajectories of trials that
last up to ten minutes at 100 Hz or more. As JSON text that is tens of megabytes and seconds
of parsing; as little-endian float32 the browser maps it straight into ``Float32Array`` views
with no parsing at all. One response is::

    uint32 (little-endian)   N, the length of the header in bytes
    N bytes                  the header, UTF-8 JSON; it holds at least "shape"
    0-3 bytes                zero padding, so that the payload starts at a multiple of 4
    prod(shape) * 4 bytes    the payload: float32, little-endian, C order, NaN = missing

``static/js/ujib.js`` reads it. The layouts are chosen for the page's access pattern:
angles are angle-major (one contiguous row per curve, handed to Plotly as it is), markers
are frame-major (one contiguous block per frame of the 3D view), and the repetition overlay
gets each repetition already resampled to 101 instants, so that overlaying five 10-minute
repetitions costs kilobytes, not five full tables.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Mapping, Sequence

import numpy as np

CONTENT_TYPE = "application/octet-stream"


def pack(header: Mapping[str, object], payload: np.ndarray) -> bytes:
    """One response body: the header (with ``shape`` added) and the payload as float32.

    Parameters
    ----------
    header : mapping
        JSON-ready values; ``shape`` is set from ``payload``.
    payload : ndarray, any shape
        Converted to little-endian float32 (a copy; the caller's array is not touched).
    """
    data = np.ascontiguousarray(payload, dtype="<f4")
    head = json.dumps({**header, "shape": list(data.shape)}, separators=(",", ":")).encode()
    pad = (-(4 + len(head))) % 4
    return b"".join((struct.pack("<I", len(head)), head, b"\0" * pad, data.tobytes()))


def unpack(body: bytes) -> tuple[dict[str, object], np.ndarray]:
    """Inverse of :func:`pack` (for tests and the benchmark)."""
    (n,) = struct.unpack_from("<I", body, 0)
    header = json.loads(body[4 : 4 + n])
    start = 4 + n + (-(4 + n)) % 4
    values = np.frombuffer(body, dtype="<f4", offset=start).reshape(header["shape"])
    return header, values


def runs(mask: np.ndarray) -> list[list[int]]:
    """``[start, stop)`` frame-index pairs of the runs of True in a 1-D mask."""
    flags = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate(([0], flags.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [[int(a), int(b)] for a, b in zip(starts, stops, strict=True)]


def angles_body(
    names: Sequence[str],
    time: np.ndarray,
    values: np.ndarray,
    filled: np.ndarray | None,
    *,
    rate_hz: float,
    first_frame: int,
) -> bytes:
    """The angle table of one trial as one response.

    Parameters
    ----------
    names : sequence of str, length n_angles
    time : ndarray, shape (n_frames,)
        Seconds.
    values : ndarray, shape (n_frames, n_angles)
        Degrees, NaN where missing.
    filled : ndarray of bool, shape (n_frames, n_angles), or None
        True where a sample uses a gap-filled marker; sent as runs, not as a mask.

    Returns
    -------
    bytes
        Payload of shape ``(1 + n_angles, n_frames)``: row 0 is the time, row ``1 + i`` is
        angle ``names[i]``. The header adds ``names``, ``rate_hz``, ``first_frame`` and
        ``filled`` (name -> list of ``[start, stop)`` index pairs, only names with fills).
    """
    table = np.asarray(values)
    if table.ndim != 2 or table.shape != (len(time), len(names)):
        raise ValueError(
            f"angle table: expected shape ({len(time)}, {len(names)}) for {len(names)} names "
            f"and {len(time)} times; found {table.shape}"
        )
    rows = np.empty((1 + table.shape[1], table.shape[0]), dtype="<f4")
    rows[0] = time
    rows[1:] = table.T
    fills: dict[str, list[list[int]]] = {}
    if filled is not None:
        mask = np.asarray(filled, dtype=bool)
        for i in np.flatnonzero(mask.any(axis=0)):
            fills[names[i]] = runs(mask[:, i])
    header = {
        "names": list(names),
        "rate_hz": float(rate_hz),
        "first_frame": int(first_frame),
        "filled": fills,
    }
    return pack(header, rows)


def markers_body(
    names: Sequence[str],
    frames: np.ndarray,
    points: np.ndarray,
    *,
    rate_hz: float,
    step: int,
    segments: Sequence[tuple[str, str]],
) -> bytes:
    """Marker positions of one trial, every ``step``-th frame, as one response.

    Parameters
    ----------
    names : sequence of str, length n_markers
    frames : ndarray of int, shape (n_frames,)
    points : ndarray, shape (n_frames, n_markers, 3)
        Millimetres, NaN where missing.
    step : int
        Keep frames ``0, step, 2 step, ...``: the 3D view shows one frame at a time, so a long
        trial is sent at a coarser frame spacing (the page says which).
    segments : sequence of (str, str)
        Marker pairs drawn as lines; pairs naming a marker not in ``names`` are dropped.

    Returns
    -------
    bytes
        Payload of shape ``(n_kept, n_markers, 3)``; the header adds ``names``, ``frames``
        (the kept frame numbers), ``rate_hz``, ``step`` and ``segments`` (index pairs).
    """
    pts = np.asarray(points)
    if pts.ndim != 3 or pts.shape[1:] != (len(names), 3) or pts.shape[0] != len(frames):
        raise ValueError(
            f"marker positions: expected shape ({len(frames)}, {len(names)}, 3); found {pts.shape}"
        )
    if step < 1:
        raise ValueError(f"frame step: expected a whole number >= 1; found {step}")
    index = {n: i for i, n in enumerate(names)}
    pairs = [[index[a], index[b]] for a, b in segments if a in index and b in index]
    kept = np.asarray(frames)[::step]
    header = {
        "names": list(names),
        "frames": [int(f) for f in kept],
        "rate_hz": float(rate_hz),
        "step": int(step),
        "segments": pairs,
    }
    return pack(header, pts[::step])


def normalised_body(names: Sequence[str], values: np.ndarray, points: int = 101) -> bytes:
    """The angles of one trial resampled to ``points`` instants of 0..100 % of its duration.

    What the repetition overlay needs of each repetition: a few kilobytes instead of the
    whole table. Linear interpolation between the two neighbouring frames; an instant next
    to a missing frame is missing (NaN propagates).

    Parameters
    ----------
    values : ndarray, shape (n_frames, n_angles)

    Returns
    -------
    bytes
        Payload of shape ``(n_angles, points)``; the header adds ``names`` and ``n_frames``.
    """
    table = np.asarray(values, dtype=np.float64)
    if table.ndim != 2 or table.shape[1] != len(names) or table.shape[0] < 1:
        raise ValueError(
            f"angle table: expected shape (n_frames >= 1, {len(names)}); found {table.shape}"
        )
    position = np.linspace(0.0, table.shape[0] - 1, points)
    lo = np.floor(position).astype(int)
    hi = np.minimum(lo + 1, table.shape[0] - 1)
    w = (position - lo)[:, None]
    resampled = table[lo] * (1.0 - w) + table[hi] * w  # (points, n_angles)
    return pack({"names": list(names), "n_frames": int(table.shape[0])}, resampled.T)
