"""Speed of the table writers on a simulated 10-minute, 100 Hz task (60,000 frames).

Simulates a session, processes it, then writes the task's three tables as
``pipeline.write_outputs`` does (``.mot``, ``_angles.csv``, ``.trc``) into a temporary
directory and prints, without asserting anything:

- the compilation of the formatter's kernels: the first call in a new process with an empty
  kernel cache (numba compiles), and with the cache filled (the compiled code is loaded);
- the first call of each writer in this process, apart (it loads or compiles the kernels);
- then the best of ``--repeat`` runs of each writer, each into a new file, with its size
  and rate, and the total of the three.

Usage: python benchmarks/bench_write.py [--minutes 10] [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from kinematics import markers, pipeline
from kinematics.io.angles_csv import write_angles_csv
from kinematics.io.mot import write_mot
from kinematics.io.trc import write_trc
from kinematics.simulate import simulate_session

FIRST_CALL = """
import time
t0 = time.perf_counter()
import numpy as np
from kinematics.io.fastfmt import format_table
t1 = time.perf_counter()
format_table([(np.array([1, 2]), 0), (np.array([[0.5, -2.25]] * 2), 4), (np.ones(2) > 0, 0)])
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def first_call_in_new_process(cache: str) -> tuple[float, float]:
    """Seconds to import the formatter and to make its first call, in a new process."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    out = subprocess.run(
        [sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True, check=True
    )
    t_import, t_call = map(float, out.stdout.split())
    return t_import, t_call


def timed(fn: Callable[[Path], object], path: Path) -> float:
    t0 = time.perf_counter()
    fn(path)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as cache:
        cold = first_call_in_new_process(cache)
        warm = first_call_in_new_process(cache)
    print(f"formatter import, new process:        {cold[0]:.2f} s")
    print(f"first call, empty kernel cache:       {cold[1]:.2f} s (compilation)")
    print(f"first call, kernel cache filled:      {warm[1]:.2f} s (loading the compiled code)")

    session = simulate_session(seed=0, duration_s=60.0 * args.minutes)
    result = pipeline.process_session(
        session.ref1, session.ref2, [session.task], pipeline.ProcessOptions()
    )
    task = result.tasks[0]
    table = task.angles
    n = table.frames.shape[0]
    mot_values = table.values[:, [table.names.index(c) for c in table.mot_columns]]
    interpolated = {m for m, how in task.qc["cmc34"].items() if how == "interpolated"}  # type: ignore[attr-defined]
    measured = {
        markers.display_name(m, result.side): p
        for m, p in task.markers.items()
        if m not in interpolated
    }
    cells = {
        "mot": n * (1 + len(table.mot_columns)),
        "_angles.csv": n * (2 + 2 * len(table.names)),
        "trc": n * (2 + 3 * len(measured) + 1),
    }
    print(f"task: {n} frames, {len(table.names)} angles ({len(table.mot_columns)} in the .mot), "
          f"{len(measured)} markers")  # fmt: skip

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        writers: dict[str, tuple[Path, Callable[[Path], object]]] = {
            "mot": (
                out / "task.mot",
                lambda p: write_mot(p, table.time, table.mot_columns, mot_values, name="task"),
            ),
            "_angles.csv": (out / "task_angles.csv", lambda p: write_angles_csv(p, table)),
            "trc": (
                out / "task.trc",
                lambda p: write_trc(p, table.frames, task.capture.rate_hz, measured),
            ),
        }
        for label, (path, write) in writers.items():
            print(f"first call, write {label:12s}     {timed(write, path):.3f} s")
        total = 0.0
        for label, (path, write) in writers.items():
            times = []
            for _ in range(args.repeat):
                path.unlink()  # a new file each time, as in a new output directory
                times.append(timed(write, path))
            best = min(times)
            total += best
            size = path.stat().st_size / 1e6
            print(
                f"write {label:12s} {best:6.3f} s  {size:5.1f} MB  {size / best:5.0f} MB/s  "
                f"{cells[label] / best / 1e6:5.1f} M cells/s"
            )
        print(f"all three tables     {total:6.3f} s")


if __name__ == "__main__":
    main()
