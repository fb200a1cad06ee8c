"""The paper's Table 3 on simulated hands: measured vs interpolated CMC3/CMC4.

For ten simulated subjects whose CMC3/CMC4 markers sit off the CMC2-CMC5 line and whose
palm arches during the grasp (CMC4/CMC5 flexion), process each grasp twice — with the
measured markers and with interpolated ones — and print, per angle that changes, the mean
over subjects of the mean absolute difference and the largest difference (degrees).

Usage: python benchmarks/cmc34_experiment.py [--offset-mm 4] [--cmc45-deg 5] [--subjects 10]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from kinematics import angles, pipeline
from kinematics.simulate import simulate_session


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--offset-mm", type=float, default=4.0)
    parser.add_argument("--cmc45-deg", type=float, default=5.0)
    parser.add_argument("--subjects", type=int, default=10)
    args = parser.parse_args()
    columns = (*angles.MOT_HAND_COLUMNS, "uji_wrist_flexion", "uji_wrist_deviation")
    means = {c: [] for c in columns}
    worst = dict.fromkeys(columns, 0.0)
    base = pipeline.ProcessOptions()
    for seed in range(args.subjects):
        sim = simulate_session(
            seed=seed, cmc34_offset_mm=args.offset_mm, cmc45_amplitude_deg=args.cmc45_deg
        )
        measured, interpolated = (
            pipeline.process_session(sim.ref1, sim.ref2, [sim.task], replace(base, cmc34=m))
            .tasks[0]
            .angles
            for m in ("measured", "interpolate")
        )
        for c in columns:
            diff = np.abs(measured.column(c) - interpolated.column(c))
            means[c].append(float(np.nanmean(diff)))
            worst[c] = max(worst[c], float(np.nanmax(diff)))
    print(
        f"{args.subjects} simulated subjects, CMC3/CMC4 {args.offset_mm} mm off the line, "
        f"CMC4/CMC5 flexion up to {args.cmc45_deg} deg during the grasp"
    )
    print(f"{'angle':24s} {'mean |diff| deg':>16s} {'max |diff| deg':>15s}")
    for c in columns:
        if worst[c] > 1e-9:
            print(f"{c:24s} {np.mean(means[c]):16.3f} {worst[c]:15.3f}")
    unchanged = [c for c in columns if worst[c] <= 1e-9]
    print(f"unchanged (|diff| <= 1e-9 deg): {len(unchanged)} angles")


if __name__ == "__main__":
    main()
