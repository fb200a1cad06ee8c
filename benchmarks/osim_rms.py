"""How closely OpenSim's model reproduces simulated markers, at 0, 0.5 and 1 mm of noise.

Each row is one simulated session (grasp without axial rotation, which the model has no
coordinate for) processed as a lab would: the pipeline writes its outputs, then the figures
are those ``python -m kinematics validate-opensim`` prints for the folder: the lab RMS over
every marker and frame (the figure held to the command's default threshold), then for the
hand markers after the per-frame palm fit the RMS, the worst frame's RMS and the worst
single distance, millimetres. Rows with a low-pass cutoff filter the markers before the
angles.

Run: ``python benchmarks/osim_rms.py [--seeds 3]`` (needs the opensim package).
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from kinematics import pipeline
from kinematics.osim_validate import check_task, load_model
from kinematics.simulate import simulate_session
from kinematics.validate_opensim import MAX_RMS_MM

NOISE_MM = (0.0, 0.5, 1.0)


def figures(
    seed: int, hand: str, noise_mm: float, lowpass_hz: float | None, omit_cmc34: bool = False
) -> tuple[float, float, float, float]:
    sim = simulate_session(
        seed=seed, hand=hand, noise_mm=noise_mm, omit_cmc34=omit_cmc34, axial=False
    )
    options = replace(pipeline.ProcessOptions(), lowpass_hz=lowpass_hz)
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], options)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        pipeline.write_outputs(result, folder)
        model = load_model(folder / "model.osim")
        name = result.tasks[0].name
        check = check_task(model, folder / f"{name}.mot", folder / f"{name}.trc")
    hand = check.hand
    return check.lab.rms_mm, hand.rms_mm, float(np.nanmax(hand.frame_rms_mm)), hand.worst[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    import opensim

    opensim.Logger.removeFileSink()
    opensim.Logger.setLevelString("Warn")
    print(
        f"{'noise mm':>8} {'low-pass':>8} {'hand':>5} {'CMC3/4':>12} {'seed':>4} "
        f"{'lab RMS':>8} {'RMS mm':>8} {'worst frame':>11} {'worst mm':>8}  at {MAX_RMS_MM:g} mm"
    )
    rows = [
        (noise, lowpass, hand, omit, seed)
        for lowpass in (None, 6.0)
        for noise in NOISE_MM
        for hand in ("right", "left")
        for omit in (False, True)
        for seed in range(args.seeds)
        if not (lowpass and noise == 0.0)
    ]
    summary: dict[tuple[float, float | None], list[float]] = {}
    for noise, lowpass, hand, omit, seed in rows:
        lab, rms, frame, worst = figures(seed, hand, noise, lowpass, omit)
        summary.setdefault((noise, lowpass), []).append(lab)
        print(
            f"{noise:8.1f} {lowpass or 0:8.0f} {hand:>5} "
            f"{'interpolated' if omit else 'measured':>12} {seed:4d} {lab:8.3f} {rms:8.3f} "
            f"{frame:11.3f} {worst:8.3f}  {'ok' if lab <= MAX_RMS_MM else 'FAIL'}"
        )
    print("\nmean lab RMS (mm) over the rows above:")
    for (noise, lowpass), values in summary.items():
        cutoff = f"low-pass {lowpass:g} Hz" if lowpass else "unfiltered"
        print(f"  noise {noise:.1f} mm, {cutoff}: {np.mean(values):.3f} (max {max(values):.3f})")


if __name__ == "__main__":
    main()
