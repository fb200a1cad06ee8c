"""``manage.py import_bids``: a dataset's bids.zip into a lab, subjects, sessions, trials,
events and queued runs as they were; twice imports nothing twice; clear refusals."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import pytest
from django.core.management import CommandError, call_command
from django.test import TestCase

from kinematics.bids import DatasetInfo, Participant, recording_from_capture, write_bids
from kinematics.simulate import simulate_session
from tests.web.datasets.conftest import build
from ujiweb.events import services as events
from ujiweb.labs.models import Role
from ujiweb.processing.models import ProcessingRun
from ujiweb.studies import services as studies
from ujiweb.studies.models import Session, StoredFile, Subject

pytestmark = pytest.mark.django_db


def run(*args, **options) -> tuple[str, str]:
    """The command's output; the runs it queues are sent as after a real commit."""
    out, err = io.StringIO(), io.StringIO()
    with TestCase.captureOnCommitCallbacks(execute=True):
        call_command("import_bids", *map(str, args), stdout=out, stderr=err, **options)
    return out.getvalue(), err.getvalue()


@pytest.fixture
def target(make_user, make_lab):
    zed = make_user("zed")
    return {"user": zed, "lab": make_lab("Lab Z", {zed: Role.MANAGER})}


def test_a_built_dataset_imports_into_another_lab_as_it_was_and_only_once(
    frozen, target, sent, tmp_path
):
    alice, first = frozen["alice"], frozen["sessions"][0]
    trial = first.trials.order_by("position").first()
    start = trial.results.get().first_frame
    events.set_events(user=alice, trial=trial, events={"onset": start + 10, "event": start + 90})
    studies.update_trial(user=alice, trial=trial, object_name="Bottle, 60 mm")
    version = build(frozen["version"])
    archive = tmp_path / "bids.zip"
    with version.files.get(path="bids.zip").file.open("rb") as f:
        archive.write_bytes(f.read())
    before = len(sent)

    out, _ = run(archive, lab="Lab Z")

    lab = target["lab"]
    assert out.count("imported subject") == 3 and "3 session(s) imported, 0 skipped" in out
    subjects = {s.code: s for s in Subject.objects.filter(lab=lab)}
    assert sorted(subjects) == ["A1", "A2", "B1"]
    a1 = subjects["A1"]
    assert (a1.sex, a1.age_years, a1.hand_length_mm) == ("female", 30, 180.0)
    assert subjects["A2"].sex == "male"
    imported = Session.objects.get(subject=a1)
    assert (imported.date.isoformat(), imported.protocol) == ("2026-03-02", "SHAP")
    assert imported.created_by == target["user"]
    got = [
        (t.label, t.grasp_type, t.object_name, t.repetition)
        for t in imported.trials.order_by("position")
    ]
    assert got == [
        ("Cyl", 1, "Bottle, 60 mm", 1),
        ("Cyl", 1, "", 2),
        ("Pinch", 9, "", 1),
    ]
    moved = imported.trials.order_by("position").first()
    assert {e.name: e.frame for e in moved.events.all()} == {
        "onset": start + 10,
        "event": start + 90,
    }
    assert moved.event_frame == start + 90  # the event named "event" is the trial's event frame
    # one run queued per session, with the options the angles were computed with
    assert len(sent) == before + 3
    queued = ProcessingRun.objects.get(pk__in=sent[before:], session=imported)
    original = first.runs.get()
    resolved = first.trials.first().results.get().qc["resolved"]
    assert queued.parameters == {
        **original.parameters,
        "side": resolved["side"],
        "cmc34": resolved["cmc34"],
    }
    files_before = StoredFile.objects.count()

    again, _ = run(archive, lab="Lab Z")

    assert again.count("skipped subject") == 3 and "0 session(s) imported, 3 skipped" in again
    assert f"already stored as session {imported.public_id}" in again
    assert Session.objects.filter(subject__lab=lab).count() == 3
    assert StoredFile.objects.count() == files_before and len(sent) == before + 3


def _small_tree(root: Path, *, sex: str = "F") -> Path:
    """A tree of one session's markers (Ref1, Ref2, one task), no derived angles."""
    sim = simulate_session(seed=21, duration_s=1.0)
    common = {"subject": "P01", "session": "day1", "side": "right"}
    recordings = [
        recording_from_capture(sim.ref1, task_name="Ref1", role="ref1", **common),
        recording_from_capture(sim.ref2, task_name="Ref2", role="ref2", **common),
        recording_from_capture(sim.task, task_name="grasp", **common),
    ]
    dated = [r.__class__(**{**r.__dict__, "session_date": "2026-05-04"}) for r in recordings]
    info = DatasetInfo(name="Small", licence_spdx="CC0-1.0")
    write_bids(root, info, [Participant("P01", sex=sex, age_years=41.0)], iter(dated))
    return root


def test_a_tree_without_derived_angles_is_processed_with_the_default_options(
    target, sent, tmp_path
):
    out, _ = run(_small_tree(tmp_path / "tree"), lab="Lab Z")
    session = Session.objects.get(subject__code="P01", subject__lab=target["lab"])
    assert "1 session(s) imported" in out and session.subject.age_years == 41
    assert session.runs.get().parameters == {
        "side": "right", "cmc34": "auto", "max_gap": 10, "lowpass_hz": None, "profile": None,
    }  # fmt: skip


def test_a_subject_code_the_lab_uses_for_someone_else_refuses_its_sessions(target, sent, tmp_path):
    Subject.objects.create(lab=target["lab"], code="P01", sex="male")
    err = io.StringIO()
    with pytest.raises(CommandError, match="1 session.s. refused"):
        call_command("import_bids", str(_small_tree(tmp_path / "tree")), lab="Lab Z", stderr=err)
    assert err.getvalue() == (
        "refused subject P01, session day1: subject P01 of Lab Z has sex 'male' where the "
        "tree gives 'female'; expected the same values for the same code (or import into "
        "another lab)\n"
    )
    assert Session.objects.count() == 0 and StoredFile.objects.count() == 0 and not sent


def test_a_lab_that_does_not_exist_is_named(target, tmp_path):
    with pytest.raises(CommandError, match=r"no lab named 'Lab Q'; the labs are: 'Lab Z'"):
        run(tmp_path, lab="Lab Q")


def test_an_owner_who_may_not_upload_in_the_lab_is_refused(target, make_user, tmp_path):
    make_user("visitor")
    with pytest.raises(CommandError, match="'visitor' is not a contributor or manager"):
        run(tmp_path, lab="Lab Z", owner="visitor")


def test_a_lab_with_two_managers_needs_an_owner(target, make_user, tmp_path):
    from ujiweb.labs import services as labs

    labs.add_member(lab=target["lab"], user=make_user("second"), role=Role.MANAGER)
    with pytest.raises(CommandError, match="has 2 managers; name the uploading user with --owner"):
        run(tmp_path, lab="Lab Z")


def test_a_tree_another_program_wrote_is_refused_naming_its_description(target, tmp_path):
    archive = tmp_path / "other.zip"
    description = {"Name": "x", "BIDSVersion": "1.9.0", "GeneratedBy": [{"Name": "fMRIPrep"}]}
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("dataset_description.json", json.dumps(description))
    with pytest.raises(CommandError, match=r"other.zip/dataset_description.json: GeneratedBy"):
        run(archive, lab="Lab Z")


def test_a_file_that_is_not_a_zip_is_refused(target, tmp_path):
    (tmp_path / "bids.zip").write_text("not a zip")
    with pytest.raises(CommandError, match="bids.zip: not a zip file"):
        run(tmp_path / "bids.zip", lab="Lab Z")
