"""The round trip with a real worker process: sessions processed, a dataset version built,
every study deleted, the version's bids.zip imported with ``manage.py import_bids`` and
processed again gives the same hand angles, metadata and events.

The tree holds marker coordinates to 4 decimals (0.1 micrometre). A capture with no more
decimals than that (Nexus writes 6 significant digits: 3 decimals at a metre) comes back as
it was uploaded and gives the stored angles exactly; the simulator's CSV files have 5, and
their angles come back within 0.002 degree.
"""

from __future__ import annotations

import datetime as dt
import io
from pathlib import Path

import numpy as np
import pytest
from django.core.files.uploadedfile import SimpleUploadedFile
from django.core.management import call_command

from kinematics.angles import HAND_ANGLES
from kinematics.io.trc import write_trc
from kinematics.options import ProcessOptions
from kinematics.simulate import simulate_session
from tests.web.cohort.conftest import task_uploads
from tests.web.conftest import wait_for
from tests.web.datasets.conftest import dataset_data
from ujiweb.datasets import services as datasets
from ujiweb.datasets.models import BuildStatus, Dataset, DatasetVersion
from ujiweb.events import services as events
from ujiweb.labs.models import Role
from ujiweb.processing import formats
from ujiweb.processing.models import ProcessingRun, RunStatus, TrialResult
from ujiweb.studies import deletion
from ujiweb.studies import services as studies
from ujiweb.studies.models import Session, StoredFile, Subject, Trial
from ujiweb.studies.services import SubjectSpec, TrialUpload

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]

TIMEOUT_S = 180
HAND = [a.name for a in HAND_ANGLES]


def _succeeded(runs) -> bool:
    states = list(ProcessingRun.objects.filter(pk__in=runs).values_list("status", "error"))
    failed = [e for s, e in states if s == RunStatus.FAILED]
    assert not failed, failed
    return len(states) == len(runs) and all(s == RunStatus.SUCCEEDED for s, _ in states)


def _trials() -> dict[tuple, dict]:
    """Every trial with its newest result, by subject, label and repetition."""
    out = {}
    for trial in Trial.objects.select_related("session__subject"):
        result = TrialResult.objects.filter(trial=trial).order_by("-pk").first()
        with result.angles.file.open("rb") as f:
            table = formats.read_angle_table(f.read(), HAND, markers=False)
        session, subject = trial.session, trial.session.subject
        run = result.run
        out[(subject.code, trial.label, trial.repetition)] = {
            "subject": (subject.sex, subject.age_years, subject.handedness)
            + (subject.hand_length_mm, subject.hand_breadth_mm),
            "session": (session.date, session.protocol),
            "trial": (trial.grasp_type, trial.object_name, trial.event_frame),
            "events": {e.name: e.frame for e in trial.events.all()},
            "options": {k: run.parameters[k] for k in ("max_gap", "lowpass_hz", "profile")},
            "resolved": result.qc["resolved"],
            "frames": table.frames,
            "angles": table.values,
            "filled": table.filled,
        }
    return out


def _four_decimal_trc(directory: Path) -> dict[str, Path]:
    """A simulated session as TRC files with 4 decimals, the tree's precision."""
    sim = simulate_session(seed=11, duration_s=3.0, noise_mm=0.2)
    directory.mkdir()
    return {
        role: write_trc(
            directory / f"{role}.trc",
            capture.frames,
            capture.rate_hz,
            {ch.name: ch.values for ch in capture.markers},
            decimals=4,
        )
        for role, capture in (("ref1", sim.ref1), ("ref2", sim.ref2), ("task", sim.task))
    }


def _upload(path: Path, name: str | None = None) -> SimpleUploadedFile:
    return SimpleUploadedFile(name or path.name, path.read_bytes())


def test_a_built_dataset_imported_into_an_emptied_database_processes_to_the_same_angles(
    start_worker, make_user, make_lab, other_sim_files, tmp_path
):
    start_worker()
    alice = make_user("alice-rt")
    lab = make_lab("Lab A", {alice: Role.MANAGER})
    trc = _four_decimal_trc(tmp_path / "trc")
    # the uploads' runs, the build and the imported runs all go to the worker on commit
    first = studies.submit_session(
        user=alice,
        lab=lab,
        ref1=_upload(trc["ref1"]),
        ref2=_upload(trc["ref2"]),
        subject=SubjectSpec(
            code="P 01", sex="female", age_years=34, handedness="right",
            hand_length_mm=181.5, hand_breadth_mm=80.25,
        ),
        trials=[
            TrialUpload(_upload(trc["task"], f"t{i}.trc"), "Cylinder", 1, repetition=i)
            for i in (1, 2)
        ],
        options=ProcessOptions(max_gap=5, lowpass_hz=8.0),
        date=dt.date(2026, 3, 2),
        protocol="SHAP",
    )  # fmt: skip
    second = studies.submit_session(
        user=alice,
        lab=lab,
        ref1=other_sim_files.uploads()[0],
        ref2=other_sim_files.uploads()[1],
        subject=SubjectSpec(code="P02", sex="male", age_years=29),
        trials=task_uploads(other_sim_files, [("Pinch", 9, 1)]),
        options=ProcessOptions(cmc34="interpolate"),
        date=dt.date(2026, 3, 9),
    )
    runs = [s.runs.get().pk for s in (first, second)]
    wait_for(lambda: _succeeded(runs), timeout=TIMEOUT_S, what="the uploads' runs")
    trial = first.trials.order_by("position").first()
    start = trial.results.get().first_frame
    events.set_events(user=alice, trial=trial, events={"onset": start + 20, "event": start + 150})
    studies.update_trial(user=alice, trial=trial, object_name="Bottle, 60 mm")
    dataset = datasets.create_dataset(user=alice, lab=lab, data=dataset_data())
    version = datasets.freeze(user=alice, dataset=dataset)
    wait_for(
        lambda: DatasetVersion.objects.get(pk=version.pk).build_status == BuildStatus.READY,
        timeout=TIMEOUT_S,
        what="the version's build",
    )
    with version.files.get(path="bids.zip").file.open("rb") as f:
        (tmp_path / "bids.zip").write_bytes(f.read())
    before = _trials()
    assert len(before) == 3

    # An empty database but for the lab and its members: nothing of the studies is left.
    Dataset.objects.all().delete()
    for subject in Subject.objects.all():
        deletion.delete_subject(user=alice, subject=subject)
    assert not any(m.objects.exists() for m in (Subject, Session, Trial, StoredFile, ProcessingRun))

    out = io.StringIO()
    call_command("import_bids", str(tmp_path / "bids.zip"), lab="Lab A", stdout=out)
    assert "2 session(s) imported" in out.getvalue()
    runs = list(ProcessingRun.objects.values_list("pk", flat=True))
    assert len(runs) == 2
    wait_for(lambda: _succeeded(runs), timeout=TIMEOUT_S, what="the imported sessions' runs")
    after = _trials()

    assert sorted(after) == sorted(before)
    for key, was in before.items():
        now = after[key]
        for part in ("subject", "session", "trial", "events", "options", "resolved"):
            assert now[part] == was[part], (key, part)
        np.testing.assert_array_equal(now["frames"], was["frames"])
        np.testing.assert_array_equal(now["filled"], was["filled"])
        if key[0] == "P 01":  # uploaded with the tree's 4 decimals: the same numbers
            np.testing.assert_array_equal(now["angles"], was["angles"])
        else:  # 5 decimals uploaded, 4 kept
            np.testing.assert_allclose(now["angles"], was["angles"], rtol=0, atol=2e-3)
            assert np.nanmax(np.abs(now["angles"] - was["angles"])) > 0
    assert after[("P 01", "Cylinder", 1)]["events"] == {"onset": start + 20, "event": start + 150}
