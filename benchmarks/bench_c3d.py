"""C3D files read or refused: CPU seconds and peak memory of each, in a bounded child.

Reads every ``.c3d`` file under the given folders (by default the test data) plus a set of
hostile files made here (the bytes ``02 50`` then random bytes, good files with bytes of
their parameter section changed at random, a file cut in half) with
:func:`kinematics.io.read_untrusted`, each in its own process so that the figures are its
own. Prints, without asserting anything, one line per file: the CPU seconds of
``read_untrusted`` (the child's start and imports included), of the header and parameter
check alone, the peak resident memory of the child, and ``read`` with its points, rate and
first frame or ``refused`` with the message; then the counts and the slowest refusal.

Usage::

    python benchmarks/bench_c3d.py [FOLDER ...] [--mutations 50]
"""

from __future__ import annotations

import argparse
import json
import random
import subprocess
import sys
import tempfile
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"

_ONE = r"""
import json, resource, sys, time
from kinematics.errors import KinematicsInputError
from kinematics.io import read_untrusted
from kinematics.io.c3d_layout import read_layout
path = sys.argv[1]
def cpu():
    own = resource.getrusage(resource.RUSAGE_SELF)
    child = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + child.ru_utime + child.ru_stime
t = time.process_time()
try:
    read_layout(path)
except KinematicsInputError:
    pass
out = {"check_s": time.process_time() - t}
t = cpu()
try:
    c = read_untrusted(path)
    out["read"] = (f"{len(c.markers) + len(c.model_outputs)} points, {c.rate_hz:g} Hz, "
                   f"first frame {c.first_frame}, {c.n_frames} frames")
except KinematicsInputError as exc:
    out["refused"] = str(exc)
out["cpu_s"] = cpu() - t
out["peak_mb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
print(json.dumps(out))
"""


def hostile(folder: Path, mutations: int) -> list[Path]:
    rng = random.Random(1)
    made = []
    for seed in range(5):
        path = folder / f"noise_{seed}.c3d"
        path.write_bytes(b"\x02\x50" + random.Random(seed).randbytes(20_000 - 2))
        made.append(path)
    good = (DATA / "c3d_org" / "sample02_pc_int.c3d").read_bytes()
    start, blocks = (good[0] - 1) * 512, good[(good[0] - 1) * 512 + 2]
    for k in range(mutations):
        raw = bytearray(good)
        for _ in range(8):
            raw[rng.randrange(start + 4, start + blocks * 512)] = rng.randrange(256)
        path = folder / f"mutated_{k}.c3d"
        path.write_bytes(bytes(raw))
        made.append(path)
    cut = folder / "cut_in_half.c3d"
    cut.write_bytes(good[: len(good) // 2])
    return [*made, cut]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="*", type=Path, default=[DATA])
    parser.add_argument("--mutations", type=int, default=50)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        files = [p for f in args.folders for p in sorted(f.rglob("*.[cC]3[dD]"))]
        files += hostile(Path(tmp), args.mutations)
        counts = {"read": 0, "refused": 0}
        slowest, slowest_check = (0.0, ""), (0.0, "")
        for path in files:
            done = subprocess.run(
                [sys.executable, "-c", _ONE, str(path)], capture_output=True, text=True
            )
            if done.returncode != 0:
                print(f"{path.name}: FAILED {done.stderr.strip().splitlines()[-1:]}")
                continue
            out = json.loads(done.stdout)
            kind = "read" if "read" in out else "refused"
            counts[kind] += 1
            if kind == "refused":
                slowest = max(slowest, (out["cpu_s"], path.name))
                slowest_check = max(slowest_check, (out["check_s"], path.name))
            print(
                f"{out['cpu_s']:6.2f} s {out['check_s']:6.3f} s {out['peak_mb']:6.0f} MB  "
                f"{path.name}: {kind} {out[kind]}"
            )
        print(f"read {counts['read']}, refused {counts['refused']}")
        print(
            f"slowest refusal: {slowest[0]:.2f} s of CPU ({slowest[1]}), the reading process's "
            f"start included; slowest header and parameter check: {slowest_check[0]:.3f} s "
            f"({slowest_check[1]})"
        )


if __name__ == "__main__":
    main()
