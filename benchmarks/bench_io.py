"""Speed of the file readers and writers on a 10-minute, 100 Hz capture (60,000 frames).

Builds a synthetic Vicon Nexus CSV export (a Model Outputs section with 3 arm outputs, then
a Trajectories section with 33 markers, CRLF, 1% of the samples missing) in a temporary
directory, or takes the export given with ``--csv``, then prints, without asserting anything:

- the parse time of ``pandas.read_csv`` (one call per section, ``skiprows`` past its header;
  with ``--csv``, the Trajectories section only), of ``pyarrow.csv.read_csv`` (the numeric
  rows of every section, every column float64, empty cells null: parsing only, without
  the copy to a numpy matrix the readers need) and of ``read_vicon_csv`` (the whole file,
  both sections, headers and checks included), and their ratios; read figures are the best
  of ``--repeat`` runs after a first one;
- the first ``read_vicon_csv`` in a new process, once with an empty kernel cache (numba
  compiles the parser) and once with the cache filled, and the compilation time they imply;
- the write times of ``write_mot`` (30 angle columns), ``write_trc`` (33 markers) and
  ``write_angles_csv`` (75 angles and their 75 fill flags), and the text formatting rate.

Usage: python benchmarks/bench_io.py [--frames 60000] [--repeat 3] [--csv PATH]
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

import numpy as np
import pandas as pd

from kinematics.capture import Capture, Channel
from kinematics.io.angles_csv import write_angles_csv
from kinematics.io.mot import write_mot
from kinematics.io.trc import write_trc
from kinematics.io.vicon_csv import read_vicon_csv, write_vicon_csv
from kinematics.pipeline import AngleTable


def best_of(repeat: int, fn: Callable[[], object]) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def synthetic_capture(n: int, rng: np.random.Generator) -> Capture:
    """33 markers wandering around a hand-sized volume (mm), 3 arm outputs (deg)."""
    frames = np.arange(1, n + 1)
    markers = []
    for k in range(33):
        walk = np.cumsum(rng.normal(0, 0.5, (n, 3)), axis=0) + rng.uniform(-900, 1400, 3)
        walk[rng.random(n) < 0.01] = np.nan
        label = f"Subject 01:M{k:02d}"
        markers.append(Channel(label, label.split(":")[1], "Subject 01", "mm", walk))
    outputs = []
    for label in ("RShoulderAngles", "RElbowAngles", "RWristAngles"):
        angles = 40 * np.sin(np.linspace(0, 60, n)[:, None] + rng.uniform(0, 6, 3))
        outputs.append(Channel(f"Subject 01:{label}", label, "Subject 01", "deg", angles))
    return Capture("bench.csv", "vicon-csv", 100.0, frames, "mm", tuple(markers), tuple(outputs))


def pandas_parse(path: Path, n: int) -> None:
    """Parse both sections with pandas: Model Outputs rows 6..n+5, then the Trajectories."""
    pd.read_csv(path, skiprows=5, nrows=n, header=None)
    pd.read_csv(path, skiprows=5 + n + 1 + 5, header=None)


def section_rows(data: bytes) -> list[tuple[int, int, int]]:
    """(first byte, end byte, cells per row) of the numeric rows of every section."""
    blocks = []
    for title in (b"Model Outputs", b"Trajectories"):
        at = data.find(title)
        if at < 0:
            continue
        start = at
        for _ in range(5):  # title, rate, names, components, units
            start = data.index(b"\n", start) + 1
        stop = data.find(b"\n\r\n", start)
        stop = data.find(b"\n\n", start) if stop < 0 else stop
        stop = len(data) if stop < 0 else stop + 1
        first = data[start : data.index(b"\n", start)]
        blocks.append((start, stop, first.count(b",") + 1))
    return blocks


def arrow_parse(path: Path) -> Callable[[], object] | None:
    """``pyarrow.csv.read_csv`` of every section's numeric rows, or None without pyarrow."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
    except ImportError:
        return None
    data = pa.py_buffer(path.read_bytes())
    blocks = section_rows(data.to_pybytes())

    def parse() -> None:
        for start, stop, n_cols in blocks:
            names = [f"c{i}" for i in range(n_cols)]
            pacsv.read_csv(
                pa.BufferReader(data.slice(start, stop - start)),
                read_options=pacsv.ReadOptions(column_names=names),
                convert_options=pacsv.ConvertOptions(
                    column_types=dict.fromkeys(names, pa.float64()), null_values=[""]
                ),
            )

    return parse


def header_lines(path: Path) -> int:
    """Lines before the Trajectories data rows (title, rate, names, components, units)."""
    with path.open(encoding="utf-8-sig") as fh:
        lines = fh.read().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith("Trajectories"))
    return start + 5


FIRST_READ = """
import sys, time
t0 = time.perf_counter()
from kinematics.io.vicon_csv import read_vicon_csv
t1 = time.perf_counter()
read_vicon_csv(sys.argv[1])
t2 = time.perf_counter()
read_vicon_csv(sys.argv[1])
print(t1 - t0, t2 - t1, time.perf_counter() - t2)
"""


def first_reads(csv: Path) -> list[list[float]]:
    """(import, first read, second read) in a new process: empty kernel cache, then filled."""
    runs = []
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for _ in range(2):
            done = subprocess.run(
                [sys.executable, "-c", FIRST_READ, str(csv)],
                env=env,
                check=True,
                capture_output=True,
                text=True,
            )
            runs.append([float(v) for v in done.stdout.split()])
    return runs


def report_reads(csv: Path, pandas_parse: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Print the read figures of ``csv``; return the best read and pandas times."""
    (_, t_compile, t_second), (_, t_cached, _) = first_reads(csv)
    read_vicon_csv(csv)  # the kernels compiled or loaded, as in any later call
    t_pandas = best_of(repeat, pandas_parse)
    arrow = arrow_parse(csv)
    t_arrow = best_of(repeat, arrow) if arrow is not None else float("nan")
    t_read = best_of(repeat, lambda: read_vicon_csv(csv))
    print(f"pandas.read_csv (parse)   {t_pandas:7.3f} s")
    if arrow is None:
        print("pyarrow.csv.read_csv      (pyarrow is not installed)")
    else:
        print(
            f"pyarrow.csv.read_csv      {t_arrow:7.3f} s   ratio to pandas {t_arrow / t_pandas:.2f}"
        )
    print(
        f"read_vicon_csv            {t_read:7.3f} s   ratio to pandas {t_read / t_pandas:.2f}, "
        f"to pyarrow {t_read / t_arrow:.2f}"
    )
    print(
        f"first read, new process   {t_compile:7.3f} s compiling the kernels (compilation "
        f"{t_compile - t_second:.2f} s), {t_cached:.3f} s with them cached"
    )
    return t_read, t_pandas


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=60_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--csv", type=Path, help="a Vicon Nexus CSV export to read instead")
    args = parser.parse_args()
    if args.csv is not None:
        size = args.csv.stat().st_size / 1e6
        print(f"{args.csv.name}: {size:.1f} MB")
        skip = header_lines(args.csv)
        report_reads(
            args.csv, lambda: pd.read_csv(args.csv, skiprows=skip, header=None), args.repeat
        )
        return
    n = args.frames
    rng = np.random.default_rng(0)
    capture = synthetic_capture(n, rng)

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        csv = out / "bench.csv"
        t_write_csv = best_of(1, lambda: write_vicon_csv(csv, capture, decimals=3))
        size = csv.stat().st_size / 1e6
        print(f"capture: {n} frames, 33 markers, 3 model outputs; CSV {size:.1f} MB")
        print(f"write_vicon_csv           {t_write_csv:7.3f} s")

        t_read, t_pandas = report_reads(csv, lambda: pandas_parse(csv, n), args.repeat)

        time_s = (capture.frames - 1) / capture.rate_hz
        angles = np.cumsum(rng.normal(0, 0.2, (n, 75)), axis=0)
        angles[rng.random(angles.shape) < 0.005] = np.nan
        names = tuple(f"angle_{i:02d}" for i in range(75))
        table = AngleTable(capture.frames, time_s, names, angles, rng.random((n, 75)) < 0.02)
        positions = {ch.name: ch.values for ch in capture.markers}
        cells = {
            "write_mot (30 columns)": n * 31,
            "write_trc (33 markers)": n * (2 + 99),
            "write_angles_csv (75+75)": n * 152,
        }
        writers = {
            "write_mot (30 columns)": lambda: write_mot(
                out / "t.mot", time_s, names[:30], angles[:, :30]
            ),
            "write_trc (33 markers)": lambda: write_trc(
                out / "t.trc", capture.frames, capture.rate_hz, positions
            ),
            "write_angles_csv (75+75)": lambda: write_angles_csv(out / "t_angles.csv", table),
        }
        total = 0.0
        for label, fn in writers.items():
            t = best_of(args.repeat, fn)
            total += t
            print(f"{label:25s} {t:7.3f} s   {cells[label] / t / 1e6:5.1f} M cells/s")
        print(f"all three writers         {total:7.3f} s")
        print(f"read + all writers        {t_read + total:7.3f} s   ratio to pandas parse "
              f"{(t_read + total) / t_pandas:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
