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


def test_it_names_the_system_that_wrote_a_c3d_file() -> None:
    vicon = inspect_file(DATA / "c3d" / "pyCGM_Movement_trial.c3d")
    assert vicon["writer"] == {
        "processor": "Intel",
        "company": "Vicon",
        "software": "Vicon Nexus",
        "version": "2.6.1.101432h",
    }
    sgi = inspect_file(DATA / "c3d_org" / "sample02_sgi_int.c3d")
    assert sgi["writer"] == {
        "processor": "MIPS (SGI)",
        "company": "",
        "software": "",
        "version": "",
    }
    assert (sgi["n_frames"], sgi["rate_hz"]) == (89, 50.0)
    bkin = inspect_file(DATA / "c3d_org" / "sample22_BKINtechnologies.c3d")
    assert bkin["writer"]["version"] == "Dexterit-E 2.2.4"  # MANUFACTURER:SOFTWARE_VERSION


def test_it_gives_no_writer_for_text_formats() -> None:
    assert "writer" not in inspect_file(DATA / "vicon_nexus_csv" / "pyomeca_markers.csv")
