"""Our angles against OpenSim's inverse kinematics, at 0, 0.5 and 1 mm of marker noise.

Each row is one simulated session (a grasp without axial rotation, which the model has no
coordinate for; the hand moves and turns in the lab) processed as a lab would: the pipeline
writes its outputs, then ``validate-opensim --ik`` checks the folder. Printed per row: the
lab RMS between the model markers played with our ``.mot`` and the ``.trc`` (mm), OpenSim's
IK marker error RMS (mm), the largest per-coordinate RMS difference between OpenSim's IK and
our ``.mot`` over the hand coordinates (deg) and its coordinate, and the mean over the
hand coordinates. The last rows are the
project's demo session (``manage.py demo``: seed 1, 6 s, 0.2 mm of noise, axial rotations),
its lab figures only unless ``--demo-ik``.

Run: ``python benchmarks/osim_ik.py [--seeds 2] [--duration 0.5]`` (needs the opensim
package; OpenSim's IK takes a fraction of a second per frame).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from kinematics import pipeline
from kinematics.angles import MOT_HAND_COLUMNS
from kinematics.osim_ik_check import compare_ik
from kinematics.osim_validate import check_task, import_opensim, load_model
from kinematics.simulate import simulate_session
from kinematics.validate_opensim import MAX_IK_RMS_DEG, MAX_RMS_MM, find_tasks

NOISE_MM = (0.0, 0.5, 1.0)


def row(sim, ik: bool) -> tuple[float, float, float, float, str]:
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], pipeline.ProcessOptions())
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        pipeline.write_outputs(result, folder)
        model_path, tasks = find_tasks(folder)
        model = load_model(model_path)
        task = tasks[0]
        assert task.trc is not None and task.setup is not None
        check = check_task(model, task.mot, task.trc)
        if not ik:
            return check.lab.rms_mm, check.hand.rms_mm, np.nan, np.nan, ""
        comparison = compare_ik(import_opensim(), task.setup, check.columns, check.values)
    worst, worst_rms = comparison.worst_hand
    hand = [k for k, c in enumerate(comparison.coordinates) if c in MOT_HAND_COLUMNS]
    return (
        check.lab.rms_mm,
        comparison.marker_rms_mm,
        worst_rms,
        float(np.mean(comparison.rms_deg[hand])),
        worst,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--duration", type=float, default=0.5, help="task length, s")
    parser.add_argument("--demo-ik", action="store_true", help="also run IK on the demo")
    args = parser.parse_args()
    osim = import_opensim()
    osim.Logger.setLevelString("Warn")
    print(
        f"{'noise mm':>8} {'hand':>5} {'CMC3/4':>12} {'seed':>4} {'lab RMS mm':>10} "
        f"{'IK marker mm':>12} {'IK worst deg':>12} {'IK mean deg':>11}  worst coordinate"
    )
    summary: dict[float, list[tuple[float, float, float]]] = {}
    for noise in NOISE_MM:
        for hand in ("right", "left"):
            for omit in (False, True):
                for seed in range(args.seeds):
                    sim = simulate_session(
                        seed=seed, hand=hand, omit_cmc34=omit, noise_mm=noise, axial=False,
                        duration_s=args.duration,
                    )  # fmt: skip
                    lab, marker, worst, mean, name = row(sim, ik=True)
                    summary.setdefault(noise, []).append((lab, worst, mean))
                    print(
                        f"{noise:8.1f} {hand:>5} {'interpolated' if omit else 'measured':>12} "
                        f"{seed:4d} {lab:10.3f} {marker:12.3f} {worst:12.3f} {mean:11.3f}  {name}"
                    )
    print(f"\nper noise level (thresholds: lab {MAX_RMS_MM:g} mm, IK {MAX_IK_RMS_DEG:g} deg):")
    for noise, values in summary.items():
        v = np.array(values)
        print(
            f"  noise {noise:.1f} mm: lab RMS mean {v[:, 0].mean():.3f} (max {v[:, 0].max():.3f}) "
            f"mm; IK largest coordinate RMS mean {v[:, 1].mean():.3f} (max {v[:, 1].max():.3f}) "
            f"deg; IK mean over coordinates {v[:, 2].mean():.3f} deg"
        )
    demo = simulate_session(seed=1, duration_s=6.0, noise_mm=0.2)
    lab, marker, worst, mean, name = row(demo, ik=args.demo_ik)
    second = (
        f"IK marker RMS {marker:.3f} mm; IK worst {name} {worst:.3f} deg"
        if name
        else (f"hand markers in the hand RMS {marker:.3f} mm")
    )
    print(
        f"\ndemo session (seed 1, 6 s, 0.2 mm noise, axial rotations): lab RMS {lab:.3f} mm, "
        + second
    )


if __name__ == "__main__":
    main()
