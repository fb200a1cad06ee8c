"""A small cohort: two labs, three subjects, trials of two grasp types, processed."""

from __future__ import annotations

import datetime as dt
import io

import numpy as np
import pandas as pd
import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from tests.web.api.conftest import client_for
from ujiweb.labs.models import Role
from ujiweb.processing import formats
from ujiweb.processing.models import TrialResult
from ujiweb.processing.tasks import process_run
from ujiweb.sharing import services as sharing
from ujiweb.studies.models import Visibility
from ujiweb.studies.services import SubjectSpec, TrialUpload


def task_uploads(sim_files, specs):
    """TrialUpload objects of the simulated task, one per (label, grasp, repetition)."""
    data = sim_files.task.read_bytes()
    return [
        TrialUpload(
            file=SimpleUploadedFile(f"t{i}.csv", data, "text/csv"),
            label=label,
            grasp_type=grasp,
            repetition=rep,
        )
        for i, (label, grasp, rep) in enumerate(specs)
    ]


@pytest.fixture
def cohort(make_user, make_lab, submit, sent, sim_files):
    """Lab A (alice) with subjects A1 (female, 2 sessions' worth of trials) and A2 (male);
    lab B (bob) with B1 (female), shared with lab A. Returns users, labs, sessions."""
    alice, bob, eve = make_user("alice-c"), make_user("bob-c"), make_user("eve-c")
    lab_a = make_lab("Lab A", {alice: Role.MANAGER})
    lab_b = make_lab("Lab B", {bob: Role.MANAGER})
    make_lab("Lab E", {eve: Role.MANAGER})
    sessions = []
    for user, lab, code, sex, specs in (
        (alice, lab_a, "A1", "female", [("Cyl", 1, 1), ("Cyl", 1, 2), ("Pinch", 9, 1)]),
        (alice, lab_a, "A2", "male", [("Cyl", 1, 1), ("Pinch", 9, 1)]),
        (bob, lab_b, "B1", "female", [("Cyl", 1, 1)]),
    ):
        session = submit(
            user,
            lab,
            subject=SubjectSpec(code=code, sex=sex, age_years=30, hand_length_mm=180.0),
            trials=task_uploads(sim_files, specs),
            date=dt.date(2026, 3, 2),
            protocol="SHAP",
        )
        process_run.apply(args=[sent[-1]])
        sessions.append(session)
    sharing.set_visibility(
        user=bob, session=sessions[2], visibility=Visibility.LABS, shared_with=[lab_a]
    )
    return {
        "alice": alice,
        "bob": bob,
        "eve": eve,
        "lab_a": lab_a,
        "lab_b": lab_b,
        "sessions": sessions,
        "api": {name: client_for(u) for name, u in (("alice", alice), ("bob", bob), ("eve", eve))},
    }


def stored_series(result: TrialResult, angle: str) -> np.ndarray:
    with result.angles.file.open("rb") as f:
        return formats.read_angle_table(f.read(), [angle], markers=False).values[:, 0]


def read_csv(content: bytes) -> pd.DataFrame:
    return pd.read_csv(io.BytesIO(content))
