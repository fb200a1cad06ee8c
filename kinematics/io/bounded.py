"""Reading an untrusted file in a child process, within limits of memory, CPU and output.

A reader in native code (ezc3d) can be made to allocate gigabytes, to spin, or to crash the
process by a damaged or hostile file, and a Python ``try`` cannot catch a segmentation fault.
:func:`read_capture_bounded` therefore reads the file in a fresh Python process (started
with ``python -m kinematics.io._child``, not forked, so that no lock held by another thread
of the caller is inherited) under ``setrlimit`` limits:

- ``RLIMIT_AS``: the address space the read may add to what the child holds after its
  imports (``memory_bytes``);
- ``RLIMIT_CPU``: seconds of CPU (``cpu_seconds``), plus a wall-clock timeout three times as
  long for a child that waits instead of computing;
- ``RLIMIT_FSIZE``: the size of what the child writes back (``output_bytes``), the capture
  as arrays; ``RLIMIT_CORE`` 0, so that a crash leaves no core file.

The child writes the capture (or the message of a refusal) to an unnamed temporary file
as a numpy ``.npz`` archive read back with ``allow_pickle=False``, so nothing it writes is
executed by the caller. A crash, a limit or a timeout becomes a
:class:`~kinematics.errors.KinematicsInputError` naming the file; an unexpected exception in
the child (a bug, not bad input) a ``RuntimeError`` with the child's message.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from typing import IO

import numpy as np

from kinematics.capture import Capture, Channel
from kinematics.errors import KinematicsInputError
from kinematics.io._common import PathLike, source_name

__all__ = ["ReadLimits", "read_capture_bounded", "write_capture", "load_capture"]

_MiB = 1 << 20
#: Exit status of a child that ran out of its address space (a MemoryError).
EXIT_MEMORY = 3
#: Exit status of a child whose output passed its limit (Python ignores SIGXFSZ).
EXIT_OUTPUT = 4


@dataclass(frozen=True)
class ReadLimits:
    """Limits of one bounded read.

    Attributes
    ----------
    memory_bytes : int
        Address space the read may add to the child's after its imports. Reading a C3D
        file takes about 10 times its size (ezc3d's objects, then float64 arrays).
    cpu_seconds : int
        CPU time of the child, imports included (about 1 s).
    output_bytes : int
        Size of the capture written back: 8 bytes per value read, so 3 times the size of an
        integer C3D file and up to 8 times that of a CSV of empty cells.
    """

    memory_bytes: int = 2048 * _MiB
    cpu_seconds: int = 60
    output_bytes: int = 1024 * _MiB


def read_capture_bounded(
    path: PathLike,
    *,
    name: str | None = None,
    limits: ReadLimits | None = None,
    reader: str = "kinematics.io:read_capture",
) -> Capture:
    """Read a capture file in a child process within ``limits``.

    Parameters
    ----------
    path : str or path-like
        The file.
    name : str, optional
        File name to use in messages (and to pick the reader) instead of the path's.
    limits : ReadLimits, optional
        Defaults of :class:`ReadLimits` when not given.
    reader : str
        ``"module:function"`` the child calls as ``function(path, name=name)``; by default
        :func:`kinematics.io.read_capture`.

    Returns
    -------
    Capture
        As the reader returns it.

    Raises
    ------
    KinematicsInputError
        What the reader refuses, and a child that crashed, ran out of memory, CPU time or
        output space, or did not finish in time.
    RuntimeError
        An unexpected exception in the child, with its message.
    """
    source = source_name(path, name)
    lim = limits or ReadLimits()
    command = [
        sys.executable,
        "-m",
        "kinematics.io._child",
        os.fspath(path),
        json.dumps(
            {
                "name": name,
                "reader": reader,
                "memory_bytes": lim.memory_bytes,
                "cpu_seconds": lim.cpu_seconds,
                "output_bytes": lim.output_bytes,
            }
        ),
    ]
    # one thread per numeric library in the child: thread pools reserve address space
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=out, stderr=err, env=env, close_fds=True
        )
        try:
            code = proc.wait(timeout=3 * lim.cpu_seconds + 10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise _limit(source, f"it took more than {3 * lim.cpu_seconds + 10} s") from None
        if code != 0:
            raise _failure(source, code, lim, _tail(err))
        out.seek(0)
        try:
            return load_capture(out)
        except KinematicsInputError:
            raise
        except (OSError, ValueError, KeyError) as exc:
            raise RuntimeError(f"{source}: the reader process wrote no capture ({exc})") from None


def _tail(err: IO[bytes]) -> str:
    err.seek(0, 2)
    err.seek(max(err.tell() - 2000, 0))
    return err.read().decode("utf-8", "replace").strip()


def _limit(source: str, what: str) -> KinematicsInputError:
    return KinematicsInputError(
        f"{source}: could not be read within the limits set for one file ({what}); the file "
        "is damaged or not what its name says: re-export it from the capture software"
    )


def _failure(source: str, code: int, lim: ReadLimits, stderr: str) -> Exception:
    if code == EXIT_MEMORY:
        return _limit(source, f"reading it needs more than {lim.memory_bytes / _MiB:g} MiB")
    if code in (-signal.SIGXCPU, -signal.SIGKILL):  # SIGKILL: past the hard CPU limit
        return _limit(source, f"reading it takes more than {lim.cpu_seconds} s of CPU")
    if code in (EXIT_OUTPUT, -signal.SIGXFSZ):
        return _limit(source, f"its contents exceed {lim.output_bytes / _MiB:g} MiB once read")
    if code < 0:
        return KinematicsInputError(
            f"{source}: the reader crashed on this file ({signal.Signals(-code).name}); the "
            "file is damaged: re-export it from the capture software"
        )
    return RuntimeError(f"{source}: the reader process failed (exit {code}): {stderr}")


def write_capture(f: IO[bytes], capture: Capture | None, error: str | None = None) -> None:
    """Write a capture (or the message of a refusal) as an ``.npz`` archive of plain arrays."""
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, object] = {"error": error}
    if capture is not None:
        channels = []
        for kind, group in (("m", capture.markers), ("o", capture.model_outputs)):
            for i, ch in enumerate(group):
                arrays[f"{kind}{i}"] = ch.values
                channels.append([kind, ch.label, ch.name, ch.subject, ch.units])
        arrays["frames"] = capture.frames
        meta.update(
            source=capture.source,
            format=capture.format,
            rate_hz=capture.rate_hz,
            units=capture.units,
            channels=channels,
        )
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(f, **arrays)  # type: ignore[arg-type]


def load_capture(f: IO[bytes]) -> Capture:
    """The capture :func:`write_capture` wrote; a refusal raises KinematicsInputError."""
    with np.load(f, allow_pickle=False) as data:
        meta = json.loads(data["meta"].tobytes().decode())
        if meta["error"] is not None:
            raise KinematicsInputError(meta["error"])
        groups: dict[str, list[Channel]] = {"m": [], "o": []}
        for kind, label, name, subject, units in meta["channels"]:
            values = data[f"{kind}{len(groups[kind])}"]
            groups[kind].append(Channel(label, name, subject, units, values))
        return Capture(
            source=meta["source"],
            format=meta["format"],
            rate_hz=float(meta["rate_hz"]),
            frames=data["frames"],
            units=meta["units"],
            markers=tuple(groups["m"]),
            model_outputs=tuple(groups["o"]),
        )
