"""Speed of the kinematics core on a 10-minute, 100 Hz task (60,000 frames).

Prints, without asserting anything:
- frames per second of the angle computation alone (canonical markers -> all hand angles),
- the end-to-end ``process`` time (read Ref1, Ref2 and the task, compute, write .mot,
  _angles.csv, .trc and report.json) and its ratio to the time ``pandas.read_csv`` takes
  just to parse the task file,
- the wall time of the command line ``python -m kinematics process`` on the same files, in a
  new process: once with an empty kernel cache (numba compiles every kernel) and once with
  the cache filled.

Library figures are measured after a first call, so compilation is not in them.

Usage: python benchmarks/bench_kinematics.py [--minutes 10] [--repeat 3]
"""

from __future__ import annotations

import argparse
import itertools
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from kinematics import pipeline
from kinematics.hand import hand_angles
from kinematics.io import write_vicon_csv
from kinematics.simulate import simulate_session


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def header_lines(path: Path) -> int:
    """Lines before the Trajectories data rows (title, rate, names, components, units)."""
    with path.open(encoding="utf-8-sig") as fh:
        lines = fh.read().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith("Trajectories"))
    return start + 5


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    sim = simulate_session(seed=0, duration_s=args.minutes * 60)
    n = sim.task.n_frames
    options = pipeline.ProcessOptions()
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], options)
    task = result.tasks[0]
    left = result.side == "left"
    t_angles = best_of(
        args.repeat, lambda: hand_angles(task.markers, result.reference, mirror=left)
    )
    print(
        f"task: {n} frames, {len(sim.task.markers)} markers, "
        f"{len(sim.task.model_outputs)} model outputs"
    )
    print(f"angle computation: {t_angles * 1e3:.1f} ms, {n / t_angles:,.0f} frames/s")

    with tempfile.TemporaryDirectory() as tmp:
        # Nexus writes about six significant digits (-276.862, 44.1628): three decimals on
        # millimetre positions is the closest fixed-decimal equivalent.
        (Path(tmp) / "in").mkdir()
        for capture in (sim.ref1, sim.ref2, sim.task):
            write_vicon_csv(Path(tmp) / "in" / capture.source, capture, decimals=3)
        task_file = Path(tmp) / "in" / sim.task.source
        skip = header_lines(task_file)
        t_pandas = best_of(args.repeat, lambda: pd.read_csv(task_file, skiprows=skip, header=None))
        size_mb = task_file.stat().st_size / 1e6

        runs = itertools.count()

        def end_to_end() -> None:
            # A new output folder each time, as for every processing run of the application
            # (overwriting the files of the previous repetition would time their truncation).
            out = Path(tmp) / f"out{next(runs)}"
            ref1 = pipeline.read(Path(tmp) / "in" / "ref1.csv")
            ref2 = pipeline.read(Path(tmp) / "in" / "ref2.csv")
            t = pipeline.read(task_file)
            res = pipeline.process_session(ref1, ref2, [t], options)
            pipeline.write_outputs(res, out)

        ref1 = pipeline.read(Path(tmp) / "in" / "ref1.csv")
        ref2 = pipeline.read(Path(tmp) / "in" / "ref2.csv")
        t = pipeline.read(task_file)
        res = pipeline.process_session(ref1, ref2, [t], options)
        stages = {
            "read task": best_of(args.repeat, lambda: pipeline.read(task_file)),
            "process_session": best_of(
                args.repeat, lambda: pipeline.process_session(ref1, ref2, [t], options)
            ),
            "write outputs": best_of(
                args.repeat, lambda: pipeline.write_outputs(res, Path(tmp) / f"w{next(runs)}")
            ),
        }
        t_total = best_of(args.repeat, end_to_end)
        inputs = Path(tmp) / "in"
        command = [sys.executable, "-m", "kinematics", "process", "--out", str(Path(tmp) / "cli")]
        command += ["--ref1", str(inputs / "ref1.csv"), "--ref2", str(inputs / "ref2.csv")]
        command += ["--task", str(task_file)]
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "NUMBA_CACHE_DIR": cache}
            t_cold = best_of(
                1, lambda: subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL)
            )
            t_warm = best_of(
                args.repeat,
                lambda: subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL),
            )

    print(f"task file: {size_mb:.1f} MB; pandas.read_csv parse: {t_pandas:.3f} s")
    for k, v in stages.items():
        print(f"  {k}: {v:.3f} s")
    print(f"end-to-end process: {t_total:.3f} s = {t_total / t_pandas:.2f} x the parse floor")
    print(f"command line, new process: {t_cold:.2f} s with an empty kernel cache, ", end="")
    print(f"{t_warm:.2f} s with the cache filled")
    print(f"(every figure but the cold command line is the best of {args.repeat} runs)")


if __name__ == "__main__":
    main()
