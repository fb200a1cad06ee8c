"""``python -m kinematics bids-import``: a tree back into capture files that process again
to the same angles."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import bids_cases
import numpy as np
import pytest

from kinematics import pipeline
from kinematics.angles import HAND_ANGLES
from kinematics.bids import Participant, recording_from_capture, recording_from_task, write_bids
from kinematics.cli import EXIT_BAD_INPUT, main
from kinematics.io.angles_csv import write_angles_csv
from kinematics.simulate import simulate_session

OPTIONS = pipeline.ProcessOptions(cmc34="auto", max_gap=10)


@pytest.fixture(scope="module", params=["right", "left"])
def exported(request, tmp_path_factory):
    """A session (Ref1, Ref2, one task) exported as BIDS, and its processed result."""
    sim = simulate_session(seed=7, hand=request.param, duration_s=1.0, noise_mm=0.2)
    result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], OPTIONS)
    common = {"subject": "Sujeto 1", "session": "día 1", "side": result.side}
    recs = [
        recording_from_capture(sim.ref1, task_name="Ref1", role="ref1", **common),
        recording_from_capture(sim.ref2, task_name="Ref2", role="ref2", **common),
        replace(
            recording_from_task(
                result.tasks[0], task_name="grasp", cmc34=str(result.report["cmc34"]), **common
            ),
            grasp_type=9,
            object_name="Coin",
            repetition=2,
            options=OPTIONS,
        ),
    ]
    recs = [replace(r, session_date="2026-04-01", protocol="SHAP") for r in recs]
    root = tmp_path_factory.mktemp("tree") / "bids"
    write_bids(root, bids_cases.INFO, [Participant("Sujeto 1", sex="F")], iter(recs))
    return root, result


def test_the_imported_captures_process_to_the_same_angles(exported, tmp_path, capsys):
    root, original = exported
    assert main(["bids-import", str(root), str(tmp_path / "out")]) == 0
    index = json.loads((tmp_path / "out" / "dataset.json").read_text(encoding="utf-8"))
    by_role = {r["role"]: r for r in index["recordings"]}
    assert sorted(by_role) == ["ref1", "ref2", "task"]
    files = [pipeline.read(tmp_path / "out" / by_role[r]["markers_file"]) for r in by_role]
    ref1, ref2, task = (files[list(by_role).index(r)] for r in ("ref1", "ref2", "task"))
    again = pipeline.process_session(ref1, ref2, [task], OPTIONS)
    assert again.side == original.side == by_role["task"]["side"]
    before, after = original.tasks[0].angles, again.tasks[0].angles
    # The hand angles come from the markers; the arm angles are Vicon's model outputs, which
    # travel in the angle files (the next test), not in the raw marker data.
    hand = [a.name for a in HAND_ANGLES]
    assert set(hand) <= set(after.names)
    b = np.stack([before.column(a) for a in hand], axis=1)
    a = np.stack([after.column(a) for a in hand], axis=1)
    # markers travel with 4 decimals (0.1 micrometre): the angles agree far below what the
    # markers resolve
    np.testing.assert_allclose(a, b, atol=1e-3, equal_nan=True)
    assert np.isfinite(b).mean() > 0.9
    np.testing.assert_array_equal(after.frames, before.frames)


def test_the_imported_angles_are_the_exported_ones(exported, tmp_path):
    root, original = exported
    assert main(["bids-import", str(root), str(tmp_path / "out")]) == 0
    index = json.loads((tmp_path / "out" / "dataset.json").read_text(encoding="utf-8"))
    task = next(r for r in index["recordings"] if r["role"] == "task")
    assert task["subject"] == "Sujeto 1" and task["session"] == "día 1"
    trial = ("grasp_type", "object_name", "repetition", "session_date", "protocol", "options")
    assert [task[k] for k in trial] == [9, "Coin", 2, "2026-04-01", "SHAP", OPTIONS.values()]
    assert index["participants"][0]["code"] == "Sujeto 1"
    assert index["dataset"]["licence_spdx"] == "CC-BY-4.0"
    # the same table the library writes for the task, byte for byte
    write_angles_csv(tmp_path / "direct.csv", original.tasks[0].angles)
    imported = (tmp_path / "out" / task["angles_file"]).read_bytes()
    assert imported == (tmp_path / "direct.csv").read_bytes()


def test_a_folder_that_is_not_a_bids_tree_is_refused_with_its_name(tmp_path, capsys):
    (tmp_path / "nothing").mkdir()
    assert main(["bids-import", str(tmp_path / "nothing"), str(tmp_path / "out")]) == (
        EXIT_BAD_INPUT
    )
    err = capsys.readouterr().err
    assert "nothing: no dataset_description.json" in err and err.count("\n") == 1


def test_a_damaged_motion_file_is_refused_naming_it(exported, tmp_path, capsys):
    root, _ = exported
    broken = tmp_path / "broken"
    shutil.copytree(root, broken)
    motion = next(broken.glob("sub-*/ses-*/motion/*task-grasp*_motion.tsv"))
    motion.write_bytes(motion.read_bytes() + b"1.0\t2.0\n")
    assert main(["bids-import", str(broken), str(tmp_path / "out")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"{motion.name} line " in err and "2 values, expected 87" in err


def test_a_sidecar_without_its_sampling_frequency_is_refused_naming_the_scans(
    exported, tmp_path, capsys
):
    root, _ = exported
    broken = tmp_path / "broken"
    shutil.copytree(root, broken)
    sidecar = next(broken.glob("sub-*/ses-*/motion/*task-grasp*_motion.json"))
    content = json.loads(sidecar.read_text(encoding="utf-8"))
    del content["SamplingFrequency"]
    sidecar.write_text(json.dumps(content), encoding="utf-8")
    assert main(["bids-import", str(broken), str(tmp_path / "out")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "_scans.tsv" in err and "'SamplingFrequency'" in err and "task-grasp" in err
