"""Runs lost and recovery times under injected faults: 100 uploads, 18 faults.

Runs the fault test (``tests/web/test_faults.py``) at a larger size: ``--sessions`` sessions
uploaded through the API while each of its six faults (a pool process killed, a worker's main
process killed, a database outage, database connections dropped, Redis killed and restarted,
uploads and a re-run while Redis is down) is injected ``--rounds`` times. Prints, per fault,
how many runs were queued or running when it struck, how long until all of them finished
(or "never" within ``--deadline`` seconds) and how many were lost; then the totals. The
test's own assertions decide its exit status, the figures are printed either way.

Needs what the web tests need: ``DATABASE_URL`` (PostgreSQL) and ``CELERY_BROKER_URL`` in
the environment (the fault test starts its own Redis for the workers).

Usage::

    python benchmarks/bench_faults.py [--sessions 100] [--rounds 3] [--outage 20]
        [--deadline 150] [--json figures.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sessions", type=int, default=100)
    p.add_argument("--rounds", type=int, default=3, help="each of the six faults this often")
    p.add_argument("--outage", type=float, default=20.0, help="database outage, seconds")
    p.add_argument("--deadline", type=float, default=150.0, help="wait per fault, seconds")
    p.add_argument("--json", type=Path, help="also write the figures to this file")
    return p.parse_args()


def main() -> int:
    args = parse_args()
    with tempfile.TemporaryDirectory() as work:
        report = Path(work) / "faults.json"
        env = os.environ | {
            "UJIWEB_FAULT_SESSIONS": str(args.sessions),
            "UJIWEB_FAULT_ROUNDS": str(args.rounds),
            "UJIWEB_FAULT_OUTAGE_SECONDS": str(args.outage),
            "UJIWEB_FAULT_DEADLINE_SECONDS": str(args.deadline),
            "UJIWEB_FAULT_REPORT": str(report),
        }
        cmd = [sys.executable, "-m", "pytest", "tests/web/test_faults.py", "-q", "-x",
               "-p", "no:cacheprovider"]  # fmt: skip
        status = subprocess.run(cmd, cwd=ROOT, env=env).returncode
        if not report.exists():
            print("the fault test did not get as far as its figures", file=sys.stderr)
            return status or 1
        figures = json.loads(report.read_text())
    by_kind: dict[str, dict] = {}
    for f in figures["faults"]:
        row = by_kind.setdefault(f["kind"], {"injected": 0, "lost": 0, "recoveries_s": []})
        row["injected"] += 1
        row["lost"] += f["lost"]
        row["recoveries_s"].append(f["recovered_s"])
    print("\nby kind: injected, runs lost at the deadline, recovery times (s)")
    for kind, row in by_kind.items():
        times = ", ".join("never" if t is None else f"{t:.1f}" for t in row["recoveries_s"])
        print(f"  {kind}: {row['injected']}, {row['lost']}, {times}")
    s = figures["summary"]
    print(f"runs: {s['runs']}, lost (not succeeded at the end): {s['runs lost (not succeeded)']}")
    print(f"runs by state: {s['runs by state']}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    return status


if __name__ == "__main__":
    raise SystemExit(main())
