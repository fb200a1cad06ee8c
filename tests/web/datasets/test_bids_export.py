"""A built version's Motion-BIDS tree passes the official validator (bids-validator 1.15.0,
installed from tests/bids/package.json) with zero errors, raw data and derived angles, and
carries what another installation needs to process its tasks again."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import sys
import zipfile
from collections import defaultdict
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from kinematics import pipeline
from kinematics.angles import HAND_ANGLES
from kinematics.cli import main
from kinematics.options import ProcessOptions
from tests.web.datasets.conftest import build

pytestmark = pytest.mark.django_db

_HELPER = Path(__file__).resolve().parents[2] / "bids" / "bidsvalidator.py"


def _validator():
    spec = importlib.util.spec_from_file_location("datasets_bidsvalidator", _HELPER)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_a_built_versions_bids_tree_has_no_validator_error(frozen, tmp_path):
    validator = _validator()
    if why := validator.available():
        pytest.fail(f"{why}; scripts/test installs it")
    version = build(frozen["version"])
    with version.files.get(path="bids.zip").file.open("rb") as f:
        zipfile.ZipFile(f).extractall(tmp_path / "bids")
    root = tmp_path / "bids"
    raw = validator.validate(root)
    assert [str(e) for e in raw.errors] == []
    assert raw.summary["subjects"] == ["A1", "A2", "B1"]
    derived = validator.validate(root / "derivatives" / "ujihand")
    assert [str(e) for e in derived.errors] == []
    motion = sorted(p.name for p in root.glob("sub-*/ses-*/motion/*_motion.tsv"))
    # six tasks, and Ref1 and Ref2 of each of the three sessions
    assert len(motion) == 12
    assert sum("_task-Ref1_" in m for m in motion) == sum("_task-Ref2_" in m for m in motion) == 3


def test_a_built_tree_imports_into_captures_that_process_again_to_the_stored_angles(
    frozen, tmp_path
):
    version = build(frozen["version"])
    with version.files.get(path="bids.zip").file.open("rb") as f:
        zipfile.ZipFile(f).extractall(tmp_path / "bids")
    out = tmp_path / "imported"
    assert main(["bids-import", str(tmp_path / "bids"), str(out)]) == 0
    index = json.loads((out / "dataset.json").read_text(encoding="utf-8"))
    sessions = defaultdict(dict)
    for rec in index["recordings"]:
        sessions[(rec["subject"], rec["session"])].setdefault(rec["role"], []).append(rec)
    assert len(sessions) == 3
    run_options = version.pins.first().result.run.process_options()
    hand = [a.name for a in HAND_ANGLES]
    compared = 0
    for roles in sessions.values():
        assert sorted(roles) == ["ref1", "ref2", "task"]
        (ref1,), (ref2,) = roles["ref1"], roles["ref2"]
        tasks = roles["task"]
        # The tree records the run's options as asked; the side is the one the session
        # resolved (the tasks' markers carry the model's names, no side prefix).
        recorded = {ProcessOptions.from_values(t["options"]) for t in tasks}
        assert recorded == {run_options}, recorded
        options = dataclasses.replace(run_options, side=ref1["side"])
        again = pipeline.process_session(
            pipeline.read(out / ref1["markers_file"]),
            pipeline.read(out / ref2["markers_file"]),
            [pipeline.read(out / t["markers_file"]) for t in tasks],
            options,
        )
        for rec, result in zip(tasks, again.tasks, strict=True):
            # the angles the dataset carries, which equal the stored ones (test_build.py)
            stored = pd.read_csv(out / rec["angles_file"])
            computed = np.stack([result.angles.column(a) for a in hand], axis=1)
            np.testing.assert_allclose(
                computed, stored[hand].to_numpy(float), atol=1e-3, equal_nan=True
            )
            compared += 1
    assert compared == 6
