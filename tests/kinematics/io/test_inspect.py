"""inspect_file: the JSON summary of a capture file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from kinematics.io.inspect import inspect_file, missing_runs

DATA = Path(__file__).resolve().parents[2] / "data"


def test_it_summarises_the_pyomeca_trajectories() -> None:
    info = inspect_file(DATA / "vicon_nexus_csv" / "pyomeca_markers.csv")
    assert json.loads(json.dumps(info)) == info
    assert (info["format"], info["rate_hz"], info["first_frame"], info["n_frames"]) == (
        "vicon-csv", 100.0, 1, 580
    )  # fmt: skip
    assert info["units"] == "mm" and info["subjects"] == ["boite", "Daphnee"]
    markers = {(m["subject"], m["name"]): m for m in info["markers"]}  # type: ignore[union-attr]
    assert len(markers) == 51
    lastc = markers[("Daphnee", "LASTC")]
    assert lastc["missing_frames"] >= 1 and lastc["longest_gap"] >= 1
    assert info["model_outputs"] == [] and info["notes"] == []


def test_it_lists_model_outputs_without_their_subject_prefix() -> None:
    info = inspect_file(DATA / "vicon_nexus_csv" / "pyCGM_Movement_trial_ModelOutputs.csv")
    outputs = {m["name"]: m for m in info["model_outputs"]}  # type: ignore[union-attr]
    assert outputs["RShoulderAngles"] == {
        "name": "RShoulderAngles",
        "subject": "Test",
        "units": "deg",
    }
    assert info["first_frame"] == 695 and info["markers"] == []


def test_it_says_what_it_assumed_for_the_legacy_layout() -> None:
    info = inspect_file(DATA / "vicon_nexus_csv" / "pyCGM_Sample_Static_legacyTRAJECTORIES.csv")
    assert info["format"] == "vicon-csv-legacy" and "millimetres" in info["notes"][0]  # type: ignore[index]


def test_missing_runs_counts_frames_and_the_longest_gap() -> None:
    values = np.ones((10, 3))
    values[[1, 4, 5, 6, 9], 0] = np.nan
    assert missing_runs(values) == (5, 3)
    assert missing_runs(np.ones((4, 3))) == (0, 0)
