"""The child process of :mod:`kinematics.io.bounded`: ``python -m kinematics.io._child PATH
ARGS``, ARGS a JSON object of the reader and the limits. The capture goes to standard output
as :func:`~kinematics.io.bounded.write_capture` writes it."""

from __future__ import annotations

import importlib
import json
import resource
import sys

from kinematics.errors import KinematicsInputError
from kinematics.io.bounded import EXIT_MEMORY, write_capture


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
        capture = read(path, name=args["name"])
    except KinematicsInputError as exc:
        write_capture(out, None, str(exc))
        return 0
    except MemoryError:
        return EXIT_MEMORY
    write_capture(out, capture)
    out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
