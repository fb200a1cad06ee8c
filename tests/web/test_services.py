"""Writes: uploading a session, reprocessing, replacing files, claiming runs (PostgreSQL)."""

from __future__ import annotations

import dataclasses
import datetime as dt
import hashlib

import pytest
from django.core.exceptions import PermissionDenied
from django.core.files.uploadedfile import SimpleUploadedFile
from django.http import Http404
from django.utils import timezone

from kinematics.pipeline import ProcessOptions
from ujiweb.labs import services as labs
from ujiweb.labs.models import Role
from ujiweb.processing import worker
from ujiweb.processing.models import ProcessingRun, RunStatus
from ujiweb.processing.services import RunInProgress
from ujiweb.processing.worker import Claim, Refusal
from ujiweb.studies import services as studies
from ujiweb.studies.models import Session, StoredFile, Subject, Trial
from ujiweb.studies.services import Refused, SubjectSpec, TrialUpload

from .conftest import write_sim

pytestmark = pytest.mark.django_db


def _nothing_stored():
    return (
        not Session.objects.exists()
        and not StoredFile.objects.exists()
        and not ProcessingRun.objects.exists()
    )


# --- Uploading --------------------------------------------------------------------------------


def test_it_keeps_every_upload_byte_for_byte_with_size_and_sha256(
    user, lab, submit, sim_files, sent
):
    session = submit(user, lab)

    for stored, path in [
        (session.ref1, sim_files.ref1),
        (session.ref2, sim_files.ref2),
        (session.trials.get().file, sim_files.task),
    ]:
        data = path.read_bytes()
        with stored.file.open("rb") as f:
            assert f.read() == data
        assert stored.size == len(data)
        assert stored.sha256 == hashlib.sha256(data).hexdigest()
        assert stored.original_name == path.name
        assert stored.lab == lab


def test_it_records_what_the_reader_found_in_each_file(user, lab, submit, sent):
    session = submit(user, lab)

    summary = session.trials.get().file.parse_summary
    assert summary["format"].startswith("vicon-csv")
    assert summary["rate_hz"] == 100.0
    assert summary["n_frames"] == 300
    assert summary["n_markers"] > 20


def test_it_creates_the_subject_session_and_trials_with_their_labels(user, lab, submit, sent):
    session = submit(user, lab, code="P07", protocol="SHAP")

    assert session.subject.code == "P07" and session.subject.lab == lab
    assert session.subject.hand_length_mm == 185.0
    assert session.protocol == "SHAP"
    trial = session.trials.get()
    assert (trial.label, trial.grasp_type, trial.position) == ("Cylinder grasp", 1, 0)


def test_it_queues_one_run_when_the_transaction_commits(
    user, lab, submit, sent, django_capture_on_commit_callbacks
):
    with django_capture_on_commit_callbacks(execute=True):
        session = submit(user, lab, on_commit=False)
        assert sent == []  # not before the commit: a worker must find the rows

    run = session.runs.get()
    assert sent == [run.pk]
    assert run.status == RunStatus.QUEUED
    assert [i["role"] for i in run.inputs] == ["ref1", "ref2", "task"]
    assert run.input_checksums == {
        f.original_name: f.sha256 for f in (session.ref1, session.ref2, session.trials.get().file)
    }
    assert run.code_version.startswith("kinematics ")
    assert run.parameters["cmc34"] == "auto"


def test_it_records_the_chosen_processing_options_on_the_session_and_the_run(
    user, lab, submit, sent
):
    options = ProcessOptions(side="right", cmc34="interpolate", max_gap=4, lowpass_hz=6.0)
    session = submit(user, lab, options=options)

    assert (session.side, session.cmc34, session.max_gap, session.lowpass_hz) == (
        "right",
        "interpolate",
        4,
        6.0,
    )
    assert session.runs.get().parameters == {
        "side": "right",
        "cmc34": "interpolate",
        "max_gap": 4,
        "lowpass_hz": 6.0,
        "profile": None,
    }


def test_an_unreadable_file_is_reported_on_its_field_and_nothing_is_stored(
    user, lab, submit, sim_files, sent
):
    ref1, ref2, _ = sim_files.uploads()
    garbage = SimpleUploadedFile("grasp.csv", b"\x00\x9f\x92garbage, not a capture\n" * 20)

    with pytest.raises(Refused) as rejected:
        submit(user, lab, trials=[TrialUpload(file=garbage, label="Grasp")])

    assert rejected.value.for_field("trials.0")
    assert "grasp.csv" in rejected.value.for_field("trials.0")[0]
    assert not rejected.value.for_field("ref1") and not rejected.value.for_field("ref2")
    assert _nothing_stored() and sent == []


def test_an_empty_file_is_reported_in_plain_words(user, lab, submit, sent):
    empty = SimpleUploadedFile("grasp.csv", b"")

    with pytest.raises(Refused) as rejected:
        submit(user, lab, trials=[TrialUpload(file=empty)])

    assert rejected.value.for_field("trials.0") == ["grasp.csv is empty."]
    assert _nothing_stored()


def test_a_reference_missing_a_marker_is_reported_on_that_reference(
    user, lab, submit, tmp_path, sent
):
    from kinematics.io.vicon_csv import write_vicon_csv
    from kinematics.simulate import simulate_session

    sim = simulate_session(seed=3, duration_s=2.0)
    dropped = sim.ref2.markers[5].name
    ref2 = dataclasses.replace(
        sim.ref2, markers=tuple(m for m in sim.ref2.markers if m.name != dropped)
    )
    write_vicon_csv(tmp_path / "ref2.csv", ref2)
    files = write_sim(tmp_path / "full", seed=3, duration_s=2.0)
    files = dataclasses.replace(files, ref2=tmp_path / "ref2.csv")

    with pytest.raises(Refused) as rejected:
        submit(user, lab, files=files)

    messages = rejected.value.for_field("ref2")
    assert messages and any(dropped.split(":")[-1] in m for m in messages)
    assert not rejected.value.for_field("ref1")
    assert _nothing_stored()


def test_a_task_at_another_frame_rate_is_reported_on_that_task(
    user, lab, submit, sim_files, tmp_path, sent
):
    fast = write_sim(tmp_path, seed=11, duration_s=2.0, rate_hz=120.0)
    ref1, ref2, _ = sim_files.uploads()
    task = SimpleUploadedFile("fast.csv", fast.task.read_bytes())

    with pytest.raises(Refused) as rejected:
        submit(user, lab, trials=[TrialUpload(file=task)])

    (message,) = rejected.value.for_field("trials.0")
    assert "120" in message and "100" in message
    assert _nothing_stored()


def test_a_file_in_units_other_than_mm_or_m_is_reported_on_that_file(
    user, lab, submit, sim_files, sent
):
    lines = sim_files.ref1.read_text().splitlines(keepends=True)
    lines[4] = lines[4].replace("mm", "in")  # the Trajectories units line
    inches = SimpleUploadedFile("ref1_inches.csv", "".join(lines).encode())
    _, ref2, task = sim_files.uploads()

    with pytest.raises(Refused) as rejected:
        studies.submit_session(
            user=user,
            lab=lab,
            subject=SubjectSpec(code="S01"),
            date=dt.date(2026, 1, 5),
            ref1=inches,
            ref2=ref2,
            trials=[TrialUpload(file=task)],
        )

    (message,) = rejected.value.for_field("ref1")
    assert "ref1_inches.csv" in message and "mm or m" in message
    assert _nothing_stored()


def test_every_bad_file_is_reported_at_once(user, lab, sim_files, sent):
    with pytest.raises(Refused) as rejected:
        studies.submit_session(
            user=user,
            lab=lab,
            subject=SubjectSpec(code="S01"),
            date=dt.date(2026, 1, 5),
            ref1=SimpleUploadedFile("ref1.csv", b"nonsense"),
            ref2=SimpleUploadedFile("ref2.csv", b""),
            trials=[TrialUpload(file=SimpleUploadedFile("t.csv", b"1,2,3"))],
        )

    assert {p.field for p in rejected.value.problems} == {"ref1", "ref2", "trials.0"}


def test_a_session_needs_at_least_one_task(user, lab, sim_files, sent):
    ref1, ref2, _ = sim_files.uploads()
    with pytest.raises(Refused) as rejected:
        studies.submit_session(
            user=user,
            lab=lab,
            subject=SubjectSpec(code="S01"),
            date=dt.date(2026, 1, 5),
            ref1=ref1,
            ref2=ref2,
            trials=[],
        )
    assert rejected.value.for_field("") == ["Add at least one task file."]


def test_a_grasp_type_outside_the_feix_taxonomy_is_refused(user, lab, submit, sim_files, sent):
    _, _, task = sim_files.uploads()
    with pytest.raises(Refused) as rejected:
        submit(user, lab, trials=[TrialUpload(file=task, grasp_type=34)])
    assert "Feix" in rejected.value.for_field("trials.0")[0]


def test_a_subject_code_is_unique_within_a_lab_but_not_across_labs(
    user, lab, make_lab, submit, sent
):
    submit(user, lab, code="S01")
    with pytest.raises(Refused) as rejected:
        submit(user, lab, code="S01")
    assert "already exists" in rejected.value.for_field("subject")[0]

    other = make_lab("Second Lab", {user: Role.CONTRIBUTOR})
    submit(user, other, code="S01")
    assert Subject.objects.filter(code="S01").count() == 2


def test_a_second_session_of_an_existing_subject_reuses_it(
    user, lab, submit, other_sim_files, sent
):
    first = submit(user, lab, code="S01")
    second = submit(
        user, lab, subject=first.subject, date=dt.date(2026, 4, 1), files=other_sim_files
    )
    assert second.subject == first.subject
    assert Subject.objects.count() == 1


def test_a_viewer_may_not_upload(make_user, make_lab, submit, sent):
    viewer = make_user("victor")
    lab = make_lab("Viewers' Lab", {viewer: Role.VIEWER})
    with pytest.raises(PermissionDenied):
        submit(viewer, lab)
    assert _nothing_stored()


def test_nobody_uploads_into_a_lab_they_do_not_belong_to(lab, stranger, submit, sent):
    with pytest.raises(Http404):
        submit(stranger, lab)
    assert _nothing_stored()


def test_nobody_uploads_for_another_labs_subject(user, lab, stranger, submit, sent):
    session = submit(user, lab)
    own_lab = labs.create_lab(name="Stranger's second lab", creator=stranger)
    with pytest.raises(Http404):
        submit(stranger, own_lab, subject=session.subject)


# --- Reprocessing and replacing ---------------------------------------------------------------


def _finish(run: ProcessingRun, status: str = RunStatus.SUCCEEDED) -> None:
    ProcessingRun.objects.filter(pk=run.pk).update(status=status, finished_at=timezone.now())


def test_reprocessing_creates_a_new_run_and_keeps_the_earlier_one(user, lab, submit, sent):
    session = submit(user, lab)
    first = session.runs.get()
    _finish(first)

    second = studies.reprocess_session(
        user=user, session=session, options=ProcessOptions(cmc34="interpolate")
    )

    assert session.runs.count() == 2
    first.refresh_from_db()
    assert first.status == RunStatus.SUCCEEDED and first.parameters["cmc34"] == "auto"
    assert second.status == RunStatus.QUEUED and second.parameters["cmc34"] == "interpolate"
    session.refresh_from_db()
    assert session.cmc34 == "interpolate"


def test_a_session_is_not_queued_twice_at_once(user, lab, submit, sent):
    session = submit(user, lab)
    with pytest.raises(RunInProgress):
        studies.reprocess_session(user=user, session=session)
    assert session.runs.count() == 1


def test_a_viewer_may_not_reprocess(user, lab, make_user, submit, sent):
    session = submit(user, lab)
    _finish(session.runs.get())
    viewer = make_user("victor")
    labs.add_member(lab=lab, user=viewer, role=Role.VIEWER)
    with pytest.raises(PermissionDenied):
        studies.reprocess_session(user=viewer, session=session)


def test_replacing_a_task_file_queues_a_run_on_the_new_file_and_keeps_the_old_record(
    user, lab, submit, tmp_path, sent
):
    session = submit(user, lab)
    first = session.runs.get()
    _finish(first, RunStatus.FAILED)
    old_file = session.trials.get().file
    new = write_sim(tmp_path, seed=11, duration_s=2.5)

    run = studies.replace_file(
        user=user,
        session=session,
        target=session.trials.get(),
        upload=SimpleUploadedFile("grasp_v2.csv", new.task.read_bytes()),
    )

    trial = Trial.objects.get(session=session)
    assert trial.file != old_file and trial.file.original_name == "grasp_v2.csv"
    assert run.inputs[2]["file"] == str(trial.file.public_id)
    first.refresh_from_db()
    assert first.inputs[2]["file"] == str(old_file.public_id)
    assert StoredFile.objects.filter(pk=old_file.pk).exists()


def test_a_replacement_with_problems_changes_nothing(user, lab, submit, sent):
    session = submit(user, lab)
    _finish(session.runs.get())
    before = session.ref1_id

    with pytest.raises(Refused) as rejected:
        studies.replace_file(
            user=user, session=session, target="ref1", upload=SimpleUploadedFile("r.csv", b"x")
        )

    assert rejected.value.for_field("ref1")
    session.refresh_from_db()
    assert session.ref1_id == before and session.runs.count() == 1


def test_a_file_is_not_replaced_while_the_session_is_being_processed(
    user, lab, submit, sim_files, sent
):
    session = submit(user, lab)
    ref1, _, _ = sim_files.uploads()
    with pytest.raises(RunInProgress):
        studies.replace_file(user=user, session=session, target="ref1", upload=ref1)


# --- Claims -----------------------------------------------------------------------------------


def test_only_one_of_two_workers_claims_a_queued_run(user, lab, submit, sent):
    run = submit(user, lab).runs.get()

    first = worker.claim_run(run.pk, worker="a:1")
    second = worker.claim_run(run.pk, worker="b:2")

    assert isinstance(first, Claim) and first.attempt == 1
    assert isinstance(second, Refusal) and second.reason == "busy" and second.retry_in > 0


def test_a_run_whose_lease_expired_is_claimed_again_with_a_new_attempt(
    user, lab, submit, sent, settings
):
    run = submit(user, lab).runs.get()
    dead = worker.claim_run(run.pk, worker="a:1")
    ProcessingRun.objects.filter(pk=run.pk).update(
        heartbeat_at=timezone.now() - dt.timedelta(seconds=settings.UJIWEB_RUN_LEASE_SECONDS + 1)
    )

    again = worker.claim_run(run.pk, worker="b:2")

    assert isinstance(again, Claim) and again.attempt == 2
    # The dead worker's claim is void: it can no longer write anything.
    assert not worker.record_progress(dead, 0.5, "late")
    assert not worker.record_failure(dead, message="late")
    assert worker.record_progress(again, 0.5, "Computing")


def test_a_finished_run_is_never_claimed(user, lab, submit, sent):
    run = submit(user, lab).runs.get()
    _finish(run)
    refusal = worker.claim_run(run.pk, worker="a:1")
    assert refusal == Refusal("done")
    assert worker.claim_run(10**9, worker="a:1") == Refusal("gone")


def test_a_run_released_after_a_transient_error_is_claimed_again(user, lab, submit, sent):
    run = submit(user, lab).runs.get()
    claim = worker.claim_run(run.pk, worker="a:1")
    assert worker.release_for_retry(claim, reason="OperationalError")
    run.refresh_from_db()
    assert run.status == RunStatus.QUEUED and "retry" in run.stage
    assert isinstance(worker.claim_run(run.pk, worker="a:1"), Claim)


# --- Labs -------------------------------------------------------------------------------------


def test_a_lab_keeps_at_least_one_manager(make_user, make_lab):
    boss = make_user("boss")
    lab = make_lab("Solo Lab", {boss: Role.MANAGER})
    with pytest.raises(labs.LastManagerError):
        labs.remove_member(lab=lab, user=boss)
    with pytest.raises(labs.LastManagerError):
        labs.add_member(lab=lab, user=boss, role=Role.VIEWER)


def test_only_a_manager_adds_members(make_user, make_lab):
    boss, member, newcomer = make_user("boss"), make_user("member"), make_user("new")
    lab = make_lab("Managed Lab", {boss: Role.MANAGER, member: Role.CONTRIBUTOR})
    with pytest.raises(PermissionDenied):
        labs.add_member(lab=lab, user=newcomer, role=Role.VIEWER, by=member)
    labs.add_member(lab=lab, user=newcomer, role=Role.VIEWER, by=boss)
    assert lab.memberships.filter(user=newcomer, role=Role.VIEWER).exists()
