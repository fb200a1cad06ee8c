"""Readers and writers of motion-capture files.

Readers return a :class:`kinematics.capture.Capture`: labels as the file has them, subject
split off at the first colon, frame numbers as numbered in the file, markers in millimetres,
model outputs aligned to the marker frames. Every problem with a file raises
:class:`kinematics.errors.KinematicsInputError` with a one-line message naming the file (or
the ``name`` given for it), the line and what was expected and found.

- :func:`read_capture` picks the reader: :func:`~kinematics.io.vicon_csv.read_vicon_csv`
  (Vicon Nexus CSV), :func:`~kinematics.io.c3d.read_c3d`, :func:`~kinematics.io.trc.read_trc`;
- :func:`read_untrusted` does the same for a file from someone else, C3D files in a child
  process within limits (:mod:`kinematics.io.bounded`);
- writers: :func:`~kinematics.io.mot.write_mot`, :func:`~kinematics.io.trc.write_trc`,
  :func:`~kinematics.io.angles_csv.write_angles_csv`,
  :func:`~kinematics.io.vicon_csv_writer.write_vicon_csv`; :func:`~kinematics.io.mot.read_mot`;
- :func:`~kinematics.io.inspect.inspect_file` summarises a file for the command line.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from kinematics.capture import Capture
from kinematics.errors import KinematicsInputError
from kinematics.io._common import PathLike, read_head, source_name
from kinematics.io.angles_csv import write_angles_csv
from kinematics.io.bounded import ReadLimits, read_capture_bounded
from kinematics.io.c3d import read_c3d
from kinematics.io.mot import read_mot, write_mot
from kinematics.io.trc import parse_trc, read_trc, write_trc
from kinematics.io.vicon_csv import parse_vicon_csv, read_vicon_csv
from kinematics.io.vicon_csv_writer import write_vicon_csv

__all__ = [
    "ReadLimits",
    "read_c3d",
    "read_capture",
    "read_capture_bounded",
    "read_untrusted",
    "read_mot",
    "read_trc",
    "read_vicon_csv",
    "write_angles_csv",
    "write_mot",
    "write_trc",
    "write_vicon_csv",
]

_C3D_SIGNATURE = 0x50  # the second byte of every C3D file
#: The readers of text formats and what they run on the file's bytes.
_PARSERS: dict[Callable[..., Capture], Callable[[bytes, str], Capture]] = {
    read_vicon_csv: parse_vicon_csv,
    read_trc: parse_trc,
}


def _first_cell(head: bytes) -> bytes:
    line = head.lstrip(b"\xef\xbb\xbf \r\n").split(b"\n", 1)[0]
    return line.split(b",", 1)[0].strip().lower()


def read_capture(path: PathLike, *, name: str | None = None, data: bytes | None = None) -> Capture:
    """Read a Vicon Nexus CSV, C3D or TRC file.

    The extension picks the reader (``.csv``, ``.c3d``, ``.trc``, any case); a file with
    another extension is recognised by its first bytes.

    Parameters
    ----------
    path : str or path-like
        The file.
    name : str, optional
        The file's name for messages (and for the extension), e.g. a web upload's own name
        when ``path`` is a temporary file.
    data : bytes, optional
        The file's bytes, when the caller has read them already: a Vicon CSV or TRC file is
        parsed from them (a C3D file is always read from ``path``).

    Returns
    -------
    Capture

    Raises
    ------
    KinematicsInputError
        A file of none of these formats, or any problem the reader finds.
    """
    reader = _reader_of(path, name)
    parse = _PARSERS.get(reader) if data is not None else None
    if parse is not None and data is not None:
        return parse(data, source_name(path, name))
    return reader(path, name=name)


def read_untrusted(
    path: PathLike, *, name: str | None = None, limits: ReadLimits | None = None
) -> Capture:
    """:func:`read_capture` for a file from someone else: a server's uploads.

    C3D files are read by ezc3d, native code that a damaged file can make allocate without
    bound or crash, so they are read in a child process within ``limits``
    (:func:`~kinematics.io.bounded.read_capture_bounded`). Vicon CSV and TRC files are parsed
    by this library's own code, whose failures are exceptions, and are read in this process
    (starting a child costs about a second).

    Raises
    ------
    KinematicsInputError
        As :func:`read_capture`, and for a C3D file that crashes its reader or passes a limit.
    """
    if _reader_of(path, name) is read_c3d:
        return read_capture_bounded(path, name=name, limits=limits)
    return read_capture(path, name=name)


def _reader_of(path: PathLike, name: str | None) -> Callable[..., Capture]:
    source = source_name(path, name)
    readers = {".csv": read_vicon_csv, ".c3d": read_c3d, ".trc": read_trc}
    reader = readers.get(Path(source).suffix.lower()) or readers.get(Path(path).suffix.lower())
    if reader is None:
        head = read_head(path, source, 512)
        if len(head) >= 512 and head[1] == _C3D_SIGNATURE and head[0] < 128:
            reader = read_c3d
        elif head.lstrip(b"\xef\xbb\xbf").startswith(b"PathFileType"):
            reader = read_trc
        elif _first_cell(head) in (
            b"trajectories",
            b"model outputs",
            b"devices",
            b"joints",
            b"segments",
            b"title",
        ):
            reader = read_vicon_csv
        else:
            suffix = Path(source).suffix or "no extension"
            raise KinematicsInputError(
                f"{source}: expected a Vicon Nexus CSV (.csv), C3D (.c3d) or TRC (.trc) file, "
                f"found {suffix!r} and contents of none of these formats"
            )
    return reader
