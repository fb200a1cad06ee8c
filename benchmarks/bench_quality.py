"""Speed of the quality checks on a 10-minute, 100 Hz task (60,000 frames).

Prints, without asserting anything, the best of several runs of:
- ``process_session`` on the task (which runs every check),
- the frame-by-frame task checks alone (segment lengths, exchanges, ghosts, limits, gaps),
- the checks an upload runs (references and the static-task check),
on a good session with 0.5 mm marker noise and on the same task with PIP3 and PIP4 exchanged
over a tenth of its frames.

Usage: python benchmarks/bench_quality.py [--minutes 10] [--repeat 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from kinematics import cmc34, markers, pipeline, simulate
from kinematics.quality import session as quality


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def exchanged(task, a: str, b: str, start: int, stop: int):
    values = {ch.name: ch.values for ch in task.markers}
    channels = []
    for ch in task.markers:
        v = ch.values
        if ch.name in (a, b):
            v = v.copy()
            v[start:stop] = values[b if ch.name == a else a][start:stop]
        channels.append(dataclasses.replace(ch, values=v))
    return dataclasses.replace(task, markers=tuple(channels))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    sim = simulate.simulate_session(seed=0, duration_s=60.0 * args.minutes, noise_mm=0.5)
    n = sim.task.n_frames
    options = pipeline.ProcessOptions()
    swapped = exchanged(sim.task, "PIP3", "PIP4", n // 2, n // 2 + n // 10)
    for label, task in (("good task", sim.task), ("PIP3/PIP4 exchanged", swapped)):
        pipeline.process_session(sim.ref1, sim.ref2, [task], options)  # compile the kernels
        result = pipeline.process_session(sim.ref1, sim.ref2, [task], options)
        t = result.tasks[0]
        ref = result.reference
        mapped = markers.map_markers(task, side="right")
        raw, _ = cmc34.apply_cmc34(mapped.points, "measured", source=task.source)

        def checks(t=t, ref=ref, raw=raw, source=task.source):
            quality.task_quality(
                t.markers,
                frames=t.angles.frames,
                source=source,
                raw_points=raw,
                ref1_pose=ref.ref1_pose,
                ref2_pose=ref.ref2_pose,
                posture=ref.posture,
                angle_names=t.angles.names,
                angle_values=t.angles.values,
                missing_frames={},
            )

        full = best(
            lambda task=task: pipeline.process_session(sim.ref1, sim.ref2, [task], options),
            args.repeat,
        )
        alone = best(checks, args.repeat)
        upload = best(
            lambda task=task: pipeline.check_session(sim.ref1, sim.ref2, [task], options),
            args.repeat,
        )
        print(
            f"{label}, {n} frames: process_session {full:.3f} s; task checks alone {alone:.3f} s "
            f"({n / alone:,.0f} frames/s); upload checks (check_session) {upload:.3f} s; "
            f"verdict {t.qc['quality']['verdict']}"
        )


if __name__ == "__main__":
    main()
