"""The child process of :mod:`kinematics.io.bounded`: ``python -m kinematics.io._child PATH
ARGS``, ARGS a JSON object of the reader and the limits. The capture goes to standard output
as :func:`~kinematics.io.bounded.write_capture` writes it."""

from __future__ import annotations

import errno
import importlib
import json
import resource
import sys

from kinematics.errors import KinematicsInputError
from kinematics.io.bounded import EXIT_MEMORY, EXIT_OUTPUT, write_capture


def _address_space() -> int:
    """Bytes of address space this process holds now."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[0]) * resource.getpagesize()


def _limit(kind: int, value: int) -> None:
    hard = resource.getrlimit(kind)[1]
    if hard != resource.RLIM_INFINITY:
        value = min(value, hard)
    resource.setrlimit(kind, (value, value))


def main(argv: list[str]) -> int:
    path, args = argv[0], json.loads(argv[1])
    module, _, function = args["reader"].partition(":")
    read = getattr(importlib.import_module(module), function)
    # The limits come after the imports, so that they bound the reading alone.
    _limit(resource.RLIMIT_CORE, 0)
    _limit(resource.RLIMIT_FSIZE, args["output_bytes"])
    _limit(resource.RLIMIT_AS, _address_space() + args["memory_bytes"])
    soft = args["cpu_seconds"]
    resource.setrlimit(resource.RLIMIT_CPU, (soft, soft + 1))  # SIGXCPU, then SIGKILL
    out = sys.stdout.buffer
    try:
        try:
            capture, error = read(path, name=args["name"]), None
        except KinematicsInputError as exc:
            capture, error = None, str(exc)
        write_capture(out, capture, error)
        out.flush()
    except MemoryError:
        return EXIT_MEMORY
    except OSError as exc:  # Python ignores SIGXFSZ: past RLIMIT_FSIZE, writes fail
        if exc.errno == errno.EFBIG:
            return EXIT_OUTPUT
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
