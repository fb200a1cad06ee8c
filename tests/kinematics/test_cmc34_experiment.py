"""The paper's Table 3 experiment on simulated hands whose CMC3/CMC4 sit off the CMC2-CMC5
line: processing with the measured markers and with interpolated ones differs only in the
angles whose frames use CMC3 or CMC4.

A constant offset of a proximal frame cancels in the reference compensation, so the
differences come from the palm's own motion: with CMC4/CMC5 flexing during the grasp the
interpolated markers no longer move with the bones they stand for, as on a real hand."""

from dataclasses import replace

import numpy as np
import pytest

from kinematics import angles, pipeline
from kinematics.simulate import simulate_session

#: Joints whose frames use metacarpal 3 or 4, as the paper's Table 3 lists them (the UJI
#: wrist, wrist frame -> metacarpal 3, also uses metacarpal 3 but is not an OpenSim
#: coordinate when the Vicon wrist is present).
AFFECTED = (
    "mcp3_flexion",
    "mcp3_abduction",
    "mcp4_flexion",
    "mcp4_abduction",
    "cmc4_flexion",
    "cmc5_flexion",
)


def differences(seed: int, offset_mm: float, cmc45_deg: float = 5.0) -> dict[str, float]:
    """Mean absolute difference (degrees) per .mot hand angle between the two processings."""
    sim = simulate_session(seed=seed, cmc34_offset_mm=offset_mm, cmc45_amplitude_deg=cmc45_deg)
    opts = pipeline.ProcessOptions()
    runs = {
        mode: pipeline.process_session(sim.ref1, sim.ref2, [sim.task], replace(opts, cmc34=mode))
        .tasks[0]
        .angles
        for mode in ("measured", "interpolate")
    }
    return {
        name: float(
            np.mean(np.abs(runs["measured"].column(name) - runs["interpolate"].column(name)))
        )
        for name in (*angles.MOT_HAND_COLUMNS, "uji_wrist_flexion", "uji_wrist_deviation")
    }


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_only_mcp3_mcp4_cmc4_and_cmc5_change_when_cmc3_cmc4_are_interpolated(seed):
    diff = differences(seed, offset_mm=4.0)
    unaffected = {
        n: d for n, d in diff.items() if n not in AFFECTED and not n.startswith("uji_wrist")
    }
    assert max(unaffected.values()) < 1e-9, unaffected
    # The affected angles do change, by amounts of the paper's order (about a degree).
    assert all(diff[n] > 1e-3 for n in AFFECTED), diff
    assert max(diff[n] for n in AFFECTED) < 10.0


def test_nothing_changes_when_cmc3_cmc4_lie_on_the_line():
    diff = differences(0, offset_mm=0.0)
    assert max(diff.values()) < 1e-9
