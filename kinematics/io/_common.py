"""Helpers the readers and writers share: file names, labels, reading bytes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from kinematics.capture import Channel
from kinematics.errors import KinematicsInputError

PathLike = str | os.PathLike[str]


def source_name(path: PathLike, name: str | None) -> str:
    """The name to show in messages: ``name`` when given (a web upload), else the file name."""
    return name if name is not None else Path(path).name


def read_bytes(path: PathLike, source: str) -> bytes:
    """The file's bytes; a missing or unreadable file is bad input, said in one line."""
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise KinematicsInputError(f"{source}: cannot read the file ({exc.strerror})") from None


def read_head(path: PathLike, source: str, size: int) -> bytes:
    """The first ``size`` bytes of the file (fewer if it is shorter)."""
    try:
        with open(path, "rb") as f:
            return f.read(size)
    except OSError as exc:
        raise KinematicsInputError(f"{source}: cannot read the file ({exc.strerror})") from None


def split_label(label: str) -> tuple[str, str]:
    """``(name, subject)`` of a label: the subject is the text before the FIRST colon.

    ``"Daphnee:WRIST"`` gives ``("WRIST", "Daphnee")``; ``"Subject 02:RFIN"`` gives
    ``("RFIN", "Subject 02")``; a label without colon has no subject.
    """
    subject, colon, name = label.partition(":")
    if not colon:
        return label.strip(), ""
    return name.strip(), subject.strip()


def channel(label: str, units: str, values: np.ndarray) -> Channel:
    name, subject = split_label(label)
    return Channel(label=label, name=name, subject=subject, units=units, values=values)


def unit_scale(unit: str) -> float | None:
    """Factor from a length unit to millimetres; None when the unit is not a length."""
    return {"mm": 1.0, "m": 1000.0, "cm": 10.0}.get(unit.strip().lower())


def looks_binary(head: bytes) -> bool:
    """True for data that is not text: NUL bytes, or not UTF-8 nor Windows-1252."""
    if b"\0" in head:
        return True
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # a multi-byte character cut at the end is fine
            try:
                head.decode("cp1252")
            except UnicodeDecodeError:
                return True
    return False


def decode_line(raw: bytes) -> str:
    """Text of a header line: UTF-8, or Windows-1252 as Nexus writes on Windows."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("cp1252", errors="replace")
