"""The quality checks in the application: refusals at upload (service, form and API alike),
"store anyway" with a reason (audited, shown), duplicates, and the verdicts of a run."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import zipfile

import numpy as np
import pytest
from django.core.files.uploadedfile import SimpleUploadedFile
from django.urls import reverse

from kinematics import simulate
from kinematics.io.vicon_csv_writer import write_vicon_csv
from ujiweb.audit.models import AuditAction, AuditEvent
from ujiweb.problems import Refused
from ujiweb.processing import formats
from ujiweb.processing.models import RunStatus, Verdict
from ujiweb.processing.tasks import process_run
from ujiweb.studies import services as studies
from ujiweb.studies.models import Session
from ujiweb.studies.services import TrialUpload

from .api.conftest import client_for

pytestmark = pytest.mark.django_db

SWAPPED = "looks like the thumb posture and Ref2 (ref2.csv) like the flat hand: were they swapped?"


def upload(path, name: str | None = None) -> SimpleUploadedFile:
    return SimpleUploadedFile(name or path.name, path.read_bytes(), "text/csv")


@pytest.fixture(scope="module")
def exchanged_task(tmp_path_factory):
    """The simulated task of ``sim_files`` with PIP3 and PIP4 exchanged in frames 101-160."""
    sim = simulate.simulate_session(seed=11, duration_s=3.0)
    values = {ch.name: ch.values for ch in sim.task.markers}

    def swap(ch):
        if ch.name not in ("PIP3", "PIP4"):
            return ch
        v = ch.values.copy()
        v[100:160] = values["PIP4" if ch.name == "PIP3" else "PIP3"][100:160]
        return dataclasses.replace(ch, values=v)

    task = dataclasses.replace(sim.task, markers=tuple(swap(c) for c in sim.task.markers))
    path = tmp_path_factory.mktemp("exchange") / "grasp_exchanged.csv"
    write_vicon_csv(path, task)
    return path


def swapped_uploads(sim_files):
    """Ref2's file sent as Ref1 and Ref1's as Ref2, under the names the lab typed."""
    return (
        upload(sim_files.ref2, "ref1.csv"),
        upload(sim_files.ref1, "ref2.csv"),
        upload(sim_files.task),
    )


# --- The service ---------------------------------------------------------------------------


def test_swapped_references_are_refused_on_ref1_as_an_overridable_problem(
    user, lab, submit, sim_files, sent
):
    ref1, ref2, task = swapped_uploads(sim_files)
    with pytest.raises(Refused) as caught:
        submit(user, lab, ref1=ref1, ref2=ref2, trials=[TrialUpload(file=task)])
    rejected = caught.value
    assert [(p.field, p.overridable) for p in rejected.problems] == [("ref1", True)]
    assert SWAPPED in rejected.problems[0].message
    assert rejected.overridable
    assert not Session.objects.exists() and sent == []


def test_a_refused_session_stored_anyway_keeps_the_reason_and_is_audited(
    user, lab, submit, sim_files, sent
):
    ref1, ref2, task = swapped_uploads(sim_files)
    session = submit(
        user,
        lab,
        ref1=ref1,
        ref2=ref2,
        trials=[TrialUpload(file=task)],
        override_reason="  Checked with the lab book: the files are right.  ",
    )
    session.refresh_from_db()
    assert session.override_reason == "Checked with the lab book: the files are right."
    assert session.override_by == user and session.override_at is not None
    assert [p["field"] for p in session.override_problems] == ["ref1"]
    assert SWAPPED in session.override_problems[0]["message"]
    event = AuditEvent.objects.get(action=AuditAction.STORED_ANYWAY)
    assert (event.lab, event.actor, event.via, event.object_id) == (
        lab,
        user,
        "web",
        session.public_id,
    )
    assert event.details["reason"] == session.override_reason
    assert SWAPPED in event.details["problems"][0]["message"]
    assert len(sent) == 1  # queued like any upload


def test_a_blank_reason_overrides_nothing(user, lab, submit, sim_files, sent):
    ref1, ref2, task = swapped_uploads(sim_files)
    with pytest.raises(Refused):
        submit(
            user, lab, ref1=ref1, ref2=ref2, trials=[TrialUpload(file=task)], override_reason=" "
        )
    assert not Session.objects.exists()


def test_a_problem_that_makes_processing_impossible_is_never_overridden(
    user, lab, submit, sim_files, sent
):
    ref1, ref2, _ = sim_files.uploads()
    bad = SimpleUploadedFile("broken.csv", b"this is not a capture\n", "text/csv")
    with pytest.raises(Refused) as caught:
        submit(user, lab, ref1=ref1, ref2=ref2, trials=[TrialUpload(file=bad)], override_reason="x")
    assert not caught.value.overridable
    assert not Session.objects.exists() and not AuditEvent.objects.exists()


def test_the_same_files_again_for_a_subject_are_a_warning_before_storing(
    user, lab, submit, sim_files, sent
):
    first = submit(user, lab, code="S01")
    with pytest.raises(Refused) as caught:
        submit(user, lab, subject=first.subject)
    problems = caught.value.problems
    assert [p.field for p in problems] == ["ref1", "ref2", "trials.0"]
    assert all(p.overridable for p in problems)
    assert problems[2].message.startswith("grasp.csv is already stored for subject S01")
    assert Session.objects.count() == 1
    again = submit(user, lab, subject=first.subject, override_reason="A second export, on purpose")
    assert again.subject == first.subject and Session.objects.count() == 2


def test_the_same_files_for_another_subject_are_not_duplicates(user, lab, submit, sent):
    submit(user, lab, code="S01")
    submit(user, lab, code="S02")
    assert Session.objects.count() == 2


def test_a_session_stored_anyway_takes_a_new_task_but_not_a_static_one(
    user, lab, submit, sim_files, sent
):
    ref1, ref2, task = swapped_uploads(sim_files)
    session = submit(
        user, lab, ref1=ref1, ref2=ref2, trials=[TrialUpload(file=task)], override_reason="ok"
    )
    process_run.apply(args=[sent[-1]])
    # The references' refusal was overridden once; a task added later is judged on its own.
    trial, _ = studies.add_trial(
        user=user,
        session=session,
        upload=TrialUpload(file=upload(sim_files.task, "t2.csv")),
        reprocess=False,
    )
    assert trial.position == 1
    static = TrialUpload(file=upload(sim_files.ref1, "still.csv"))
    with pytest.raises(Refused) as caught:
        studies.add_trial(user=user, session=session, upload=static, reprocess=False)
    assert [p.field for p in caught.value.problems] == ["trials.2"]
    assert "still.csv: no marker of this task moves" in caught.value.problems[0].message


# --- The form and the API: the same messages ----------------------------------------------------


def form_fields(lab, ref1, ref2, task, **extra) -> dict:
    return {
        "lab": lab.pk,
        "subject": "",
        "subject_code": "Q01",
        "sex": "unspecified",
        "handedness": "unspecified",
        "date": "2026-03-02",
        "side": "auto",
        "cmc34": "auto",
        "max_gap": "10",
        "tasks-TOTAL_FORMS": "1",
        "tasks-INITIAL_FORMS": "0",
        "tasks-0-file": task,
        "tasks-0-repetition": "1",
        "ref1": ref1,
        "ref2": ref2,
        **extra,
    }


def test_the_upload_form_refuses_swapped_references_and_offers_to_store_anyway(
    client, user, lab, sim_files, sent
):
    client.force_login(user)
    response = client.post(reverse("web:upload"), form_fields(lab, *swapped_uploads(sim_files)))
    assert response.status_code == 422
    assert any(SWAPPED in e for e in response.context["form"].errors["ref1"])
    html = response.content.decode()
    assert 'id="store-anyway"' in html and 'name="override_reason"' in html

    fields = form_fields(lab, *swapped_uploads(sim_files), store_anyway="on")
    response = client.post(reverse("web:upload"), fields)
    assert response.status_code == 400
    assert "Say why" in " ".join(response.context["form"].errors["override_reason"])

    fields["override_reason"] = "Patient cannot flatten the hand"
    fields.update(zip(("ref1", "ref2", "tasks-0-file"), swapped_uploads(sim_files), strict=True))
    response = client.post(reverse("web:upload"), fields)
    assert response.status_code == 302
    session = Session.objects.get()
    assert session.override_reason == "Patient cannot flatten the hand"
    page = client.get(reverse("web:session", args=[session.public_id])).content.decode()
    assert 'id="stored-anyway"' in page
    assert "Patient cannot flatten the hand" in page and SWAPPED in page


def test_the_api_refuses_with_the_same_message_then_stores_with_override_reason(
    user, lab, sim_files, sent
):
    api = client_for(user)

    def body(**extra):
        ref1, ref2, task = swapped_uploads(sim_files)
        return {
            "lab": str(lab.public_id),
            "subject_code": "API-Q",
            "date": "2026-05-04",
            "ref1": ref1,
            "ref2": ref2,
            "tasks": [task],
            "trials": json.dumps([{"label": "Cylinder"}]),
            **extra,
        }

    response = api.post("/api/v1/sessions/", body(), format="multipart")
    assert response.status_code == 422
    data = response.json()
    assert [(p["field"], p["overridable"]) for p in data["problems"]] == [("ref1", True)]
    assert SWAPPED in data["problems"][0]["message"]
    assert "override_reason" in data["detail"]

    response = api.post(
        "/api/v1/sessions/", body(override_reason="Known swap, fixed later"), format="multipart"
    )
    assert response.status_code == 201, response.json()
    stored = response.json()["stored_anyway"]
    assert stored["reason"] == "Known swap, fixed later" and stored["by"] == "alice"
    assert SWAPPED in stored["problems"][0]["message"]
    event = AuditEvent.objects.get(action=AuditAction.STORED_ANYWAY)
    assert event.via == "api"


# --- Verdicts of a run -----------------------------------------------------------------------


@pytest.fixture
def exchanged_session(user, lab, submit, sim_files, exchanged_task, sent):
    ref1, ref2, _ = sim_files.uploads()
    session = submit(
        user,
        lab,
        code="EX1",
        trials=[TrialUpload(file=upload(exchanged_task), label="Cylinder")],
    )
    assert process_run.apply(args=[sent[-1]]).get() == RunStatus.SUCCEEDED
    return session


def test_a_run_records_the_verdicts_of_the_session_and_its_trials(exchanged_session):
    run = exchanged_session.runs.get()
    result = run.trial_results.get()
    assert run.verdict == Verdict.FAIL and result.verdict == Verdict.FAIL
    assert len(run.verdict_reasons) == 1
    assert "markers PIP3 and PIP4 are exchanged in frames 101–160" in run.verdict_reasons[0]
    assert result.qc["quality"]["flagged_ranges"]["exchange"] == [[101, 160]]
    with result.angles.file.open("rb") as f:
        flags = formats.read_angle_table(f.read()).quality_flags
    assert np.flatnonzero(flags).tolist() == list(range(100, 160))


def test_a_good_session_passes(user, lab, submit, sent):
    session = submit(user, lab)
    process_run.apply(args=[sent[-1]])
    run = session.runs.get()
    assert (run.verdict, run.verdict_reasons) == (Verdict.PASS, [])
    assert run.trial_results.get().verdict == Verdict.PASS


def test_verdict_badges_show_on_the_dashboard_session_and_trial_pages(
    client, user, exchanged_session
):
    client.force_login(user)
    trial = exchanged_session.trials.get()
    for url in (
        reverse("web:dashboard"),
        reverse("web:session", args=[exchanged_session.public_id]),
        reverse("web:trial", args=[trial.public_id]),
    ):
        html = client.get(url).content.decode()
        assert 'class="badge verdict fail"' in html, url
    session_page = client.get(reverse("web:session", args=[exchanged_session.public_id]))
    assert "markers PIP3 and PIP4 are exchanged" in session_page.content.decode()


def test_the_api_gives_the_verdicts_and_the_per_frame_flag_in_the_exports(user, exchanged_session):
    api = client_for(user)
    detail = api.get(f"/api/v1/sessions/{exchanged_session.public_id}/").json()
    assert detail["quality"]["verdict"] == "fail"
    assert "PIP3 and PIP4" in detail["quality"]["reasons"][0]
    assert detail["latest_run"]["verdict"] == "fail"
    assert detail["stored_anyway"] is None
    trial = exchanged_session.trials.get()
    trial_detail = api.get(f"/api/v1/trials/{trial.public_id}/").json()
    assert trial_detail["result"]["verdict"] == "fail"
    assert "PIP3 and PIP4" in trial_detail["result"]["reasons"][0]

    text = api.get(f"/api/v1/trials/{trial.public_id}/angles/?format=csv").getvalue().decode()
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0][-1] == "quality_flag"
    flagged = [int(r[0]) for r in rows[1:] if r[-1] != "0"]
    assert flagged == list(range(101, 161))
    series = api.get(f"/api/v1/trials/{trial.public_id}/angles/?angles=pip3_flexion").json()
    assert [i for i, f in enumerate(series["quality_flag"]) if f] == list(range(100, 160))


def test_the_bundle_metadata_holds_the_verdicts(client, user, exchanged_session):
    client.force_login(user)
    response = client.get(reverse("files:bundle", args=[exchanged_session.public_id]))
    archive = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content)))
    name = next(n for n in archive.namelist() if n.endswith("metadata.json"))
    meta = json.loads(archive.read(name))
    assert meta["quality"]["verdict"] == "fail"
    assert meta["trials"][0]["quality"]["verdict"] == "fail"
    assert meta["session"]["stored_anyway"] is None
