"""The pages with Django's test client: what each shows, and that no page leaks another lab.

Runs are computed in this process (the task function called directly), so these tests need
no worker; the browser tests in ``tests/web/browser`` use a real one.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json

import numpy as np
import pytest
from django.urls import reverse

from kinematics import angles as dictionary
from kinematics import simulate
from ujiweb.labs.models import Role
from ujiweb.processing import tasks
from ujiweb.processing.models import RunStatus
from ujiweb.web import encoding

pytestmark = pytest.mark.django_db


GAP = slice(100, 106)  # frames of FT2 missing in the gap session


@pytest.fixture(scope="module")
def gap_files(tmp_path_factory):
    """The simulated session with a 6-frame gap in FT2 (the index fingertip) in the task."""
    from kinematics.io.vicon_csv import write_vicon_csv

    sim = simulate.simulate_session(seed=11, duration_s=3.0)
    folder = tmp_path_factory.mktemp("gap")
    paths = simulate.write_session(sim, folder)

    def with_gap(ch):
        if ch.name != "FT2":
            return ch
        values = ch.values.copy()
        values[GAP] = np.nan
        return dataclasses.replace(ch, values=values)

    task = dataclasses.replace(sim.task, markers=tuple(with_gap(c) for c in sim.task.markers))
    write_vicon_csv(paths["task"], task)
    return paths


@pytest.fixture
def processed(user, lab, submit, sent):
    """A session of ``lab`` uploaded by ``user`` and processed; returns the session."""
    session = submit(user, lab)
    tasks.process_run.apply(args=[sent[-1]])
    run = session.runs.get()
    assert run.status == RunStatus.SUCCEEDED, run.error
    return session


@pytest.fixture
def alice(client, user):
    client.force_login(user)
    return client


def _page_urls(session) -> list[str]:
    """Every page and data URL that shows something of ``session``."""
    trial = session.trials.get()
    result = trial.results.get()
    return [
        reverse("web:lab", args=[session.subject.lab.public_id]),
        reverse("web:session", args=[session.public_id]),
        reverse("web:session-status", args=[session.public_id]),
        reverse("web:trial", args=[trial.public_id]),
        reverse("web:trial-angles", args=[result.public_id]),
        reverse("web:trial-markers", args=[result.public_id]),
        reverse("web:trial-normalised", args=[result.public_id]),
    ]


def test_it_sends_an_anonymous_visitor_to_the_login_page(client):
    response = client.get(reverse("web:dashboard"))
    assert response.status_code == 302
    assert response["Location"].startswith(reverse("web:login"))


def test_the_login_page_renders_and_logs_in(client, user):
    assert client.get(reverse("web:login")).status_code == 200
    response = client.post(
        reverse("web:login"), {"username": "alice", "password": "pw-for-tests-only"}
    )
    assert response.status_code == 302
    assert client.get(reverse("web:dashboard")).status_code == 200


def test_the_dashboard_lists_subjects_sessions_and_run_status(alice, processed):
    html = alice.get(reverse("web:dashboard")).content.decode()
    assert "Hand Lab" in html
    assert processed.subject.code in html
    assert reverse("web:session", args=[processed.public_id]) in html
    assert 'class="badge succeeded"' in html


def test_the_dashboard_shows_nothing_of_another_lab(client, stranger, processed):
    client.force_login(stranger)
    html = client.get(reverse("web:dashboard")).content.decode()
    assert "Other Lab" in html
    assert "Hand Lab" not in html
    assert str(processed.public_id) not in html


def test_every_page_of_another_labs_session_is_a_404(client, stranger, processed):
    client.force_login(stranger)
    for url in _page_urls(processed):
        assert client.get(url).status_code == 404, url


def test_every_page_of_a_session_opens_for_a_viewer_of_its_lab(client, make_user, processed):
    viewer = make_user("vera")
    from ujiweb.labs import services as labs

    labs.add_member(lab=processed.subject.lab, user=viewer, role=Role.VIEWER)
    client.force_login(viewer)
    for url in _page_urls(processed):
        assert client.get(url).status_code == 200, url


def test_re_running_or_replacing_a_file_of_another_lab_is_a_404(client, stranger, processed):
    client.force_login(stranger)
    assert client.post(reverse("web:session-rerun", args=[processed.public_id])).status_code == 404
    response = client.post(reverse("web:session-replace", args=[processed.public_id]), {})
    assert response.status_code == 404


def test_a_viewer_may_not_re_run(client, make_user, processed):
    viewer = make_user("vera")
    from ujiweb.labs import services as labs

    labs.add_member(lab=processed.subject.lab, user=viewer, role=Role.VIEWER)
    client.force_login(viewer)
    response = client.post(reverse("web:session-rerun", args=[processed.public_id]))
    assert response.status_code == 403


def test_a_malformed_or_unknown_id_is_a_404(alice):
    assert alice.get("/sessions/not-a-uuid/").status_code == 404
    assert alice.get("/trials/00000000-0000-0000-0000-000000000000/").status_code == 404


def test_the_session_page_shows_reference_qc_gaps_trials_and_downloads(alice, processed):
    response = alice.get(reverse("web:session", args=[processed.public_id]))
    html = response.content.decode()
    result = processed.trials.get().results.get()
    assert 'id="reference-qc"' in html
    assert "Ref1 spread" in html
    assert f'id="gaps-{processed.trials.get().public_id}"' in html
    assert "Cylinder grasp" in html
    assert reverse("files:bundle", args=[processed.public_id]) in html
    for f in (result.mot, result.trc, result.angles_csv):
        assert reverse("files:download", args=[f.public_id]) in html


def test_the_status_endpoint_reports_the_newest_run(alice, processed):
    data = alice.get(reverse("web:session-status", args=[processed.public_id])).json()
    assert data["status"] == "succeeded"
    assert data["finished"] is True
    assert data["progress"] == 1.0


def test_the_trial_page_carries_the_angle_dictionary_groups(alice, processed):
    trial = processed.trials.get()
    response = alice.get(reverse("web:trial", args=[trial.public_id]))
    meta = json.loads(json.dumps(response.context["meta"]))  # JSON-ready
    assert [g["key"] for g in meta["groups"]] == list(dictionary.GROUPS)
    names = [a["name"] for g in meta["groups"] for a in g["angles"]]
    assert names == [a.name for a in sorted(dictionary.ALL_ANGLES, key=_group_order)]
    assert 'id="trial-meta"' in response.content.decode()


def _group_order(a):
    return dictionary.GROUPS.index(a.group)


def test_the_angle_data_is_float32_angle_major_with_the_filled_runs(alice, processed):
    result = processed.trials.get().results.get()
    body = alice.get(reverse("web:trial-angles", args=[result.public_id])).content
    header, rows = encoding.unpack(body)
    assert rows.dtype == np.dtype("<f4")
    assert rows.shape == (1 + len(header["names"]), result.n_frames)
    assert header["rate_hz"] == result.rate_hz
    np.testing.assert_allclose(np.diff(rows[0]), 1 / result.rate_hz, rtol=1e-4)
    # The summaries the worker stored come from the same table.
    summary = result.summaries.get(angle="mcp2_flexion")
    column = rows[1 + header["names"].index("mcp2_flexion")]
    assert np.nanmax(column) == pytest.approx(summary.maximum, abs=1e-3)


def test_the_marker_data_keeps_every_step_th_frame(alice, processed):
    result = processed.trials.get().results.get()
    url = reverse("web:trial-markers", args=[result.public_id])
    header, points = encoding.unpack(alice.get(url, {"step": 7}).content)
    assert points.shape[0] == len(range(0, result.n_frames, 7))
    assert points.shape[2] == 3
    assert header["frames"][1] - header["frames"][0] == 7
    assert "FT2" in header["names"]
    assert header["segments"], "the 3D view needs lines between markers"
    assert alice.get(url, {"step": "0"}).status_code == 400


def test_the_repetition_data_is_each_angle_at_101_instants_of_the_trial(alice, processed):
    result = processed.trials.get().results.get()
    _, rows = encoding.unpack(
        alice.get(reverse("web:trial-angles", args=[result.public_id])).content
    )
    header, norm = encoding.unpack(
        alice.get(reverse("web:trial-normalised", args=[result.public_id])).content
    )
    assert norm.shape == (len(header["names"]), 101)
    np.testing.assert_array_equal(norm[:, 0], rows[1:, 0])  # 0 %: the first frame
    np.testing.assert_array_equal(norm[:, -1], rows[1:, -1])  # 100 %: the last frame
    middle = (result.n_frames - 1) / 2  # 50 %: halfway between the two middle frames
    lo = int(middle)
    expected = rows[1:, lo] + (middle - lo) * (rows[1:, lo + 1] - rows[1:, lo])
    np.testing.assert_allclose(norm[:, 50], expected, atol=1e-4)


def _upload_fields(lab, **fields) -> dict:
    """The upload form's POST data for a new subject with default options, plus ``fields``."""
    return {"lab": lab.pk, **UPLOAD_DEFAULTS, **fields}


UPLOAD_DEFAULTS = {
    "subject": "",
    "subject_code": "S09",
    "sex": "unspecified",
    "handedness": "unspecified",
    "date": "2026-03-02",
    "side": "auto",
    "cmc34": "auto",
    "max_gap": "10",
    "tasks-TOTAL_FORMS": "1",
    "tasks-INITIAL_FORMS": "0",
}


def test_the_upload_form_renders_for_a_contributor(alice, lab):
    html = alice.get(reverse("web:upload")).content.decode()
    assert 'name="ref1"' in html and 'name="ref2"' in html
    assert 'name="tasks-0-file"' in html
    assert "33. Inferior pincer" in html  # the Feix numbers come from the model choices


def test_an_upload_with_an_unreadable_task_file_shows_the_problem_and_queues_nothing(
    alice, lab, sim_files, sent
):
    ref1, ref2, _ = sim_files.uploads()
    from django.core.files.uploadedfile import SimpleUploadedFile

    bad = SimpleUploadedFile("broken.csv", b"this is not a capture\n1,2,3\n", "text/csv")
    response = alice.post(
        reverse("web:upload"),
        _upload_fields(
            lab,
            ref1=ref1,
            ref2=ref2,
            **{
                "tasks-0-file": bad,
                "tasks-0-label": "Pinch",
                "tasks-0-grasp_type": "9",
                "tasks-0-repetition": "1",
            },
        ),
    )
    assert response.status_code == 422
    task_form = response.context["tasks"].forms[0]
    assert task_form.errors["file"], "the problem is shown on the task's row"
    assert "broken.csv" in " ".join(task_form.errors["file"])
    assert sent == []
    assert not lab.subjects.exists()


def _without_ft3(directory):
    from kinematics.io.vicon_csv import write_vicon_csv

    sim = simulate.simulate_session(seed=11, duration_s=3.0)
    task = dataclasses.replace(
        sim.task, markers=tuple(c for c in sim.task.markers if c.name != "FT3")
    )
    write_vicon_csv(directory / "no_ft3.csv", task)
    return directory / "no_ft3.csv", "task marker FT3 is missing"


def _at_120_hz(directory):
    from kinematics.io.vicon_csv import write_vicon_csv

    sim = simulate.simulate_session(seed=11, duration_s=3.0, rate_hz=120.0)
    write_vicon_csv(directory / "fast.csv", sim.task)
    return directory / "fast.csv", "frame rate 120 Hz differs from Ref1"


@pytest.mark.parametrize("make_bad", [_without_ft3, _at_120_hz], ids=["marker", "rate"])
def test_a_problem_with_one_task_file_is_shown_on_that_files_row_only(
    alice, lab, sim_files, sent, tmp_path, make_bad
):
    from django.core.files.uploadedfile import SimpleUploadedFile

    bad_path, expected = make_bad(tmp_path)
    ref1, ref2, good = sim_files.uploads()
    bad = SimpleUploadedFile(bad_path.name, bad_path.read_bytes(), "text/csv")
    form = _upload_fields(
        lab,
        ref1=ref1,
        ref2=ref2,
        **{
            "tasks-TOTAL_FORMS": "2",
            "tasks-0-file": good,
            "tasks-0-repetition": "1",
            "tasks-1-file": bad,
            "tasks-1-repetition": "2",
        },
    )
    response = alice.post(reverse("web:upload"), form)
    assert response.status_code == 422
    rows = response.context["tasks"].forms
    assert not rows[0].errors
    assert expected in " ".join(rows[1].errors["file"])
    assert expected in response.content.decode()
    assert sent == []


def test_a_viewer_cannot_open_the_upload_form(client, make_user, lab):
    viewer = make_user("vera")
    from ujiweb.labs import services as labs

    labs.add_member(lab=lab, user=viewer, role=Role.VIEWER)
    client.force_login(viewer)
    assert client.get(reverse("web:upload")).status_code == 403


def test_the_angle_data_marks_the_frames_that_use_a_filled_marker(
    alice, user, lab, gap_files, sent, django_capture_on_commit_callbacks
):
    from django.core.files.uploadedfile import SimpleUploadedFile

    from ujiweb.studies import services
    from ujiweb.studies.services import SubjectSpec, TrialUpload

    def up(role):
        path = gap_files[role]
        return SimpleUploadedFile(path.name, path.read_bytes(), "text/csv")

    with django_capture_on_commit_callbacks(execute=True):
        session = services.submit_session(
            user=user,
            lab=lab,
            subject=SubjectSpec(code="G01"),
            date=dt.date(2026, 3, 2),
            ref1=up("ref1"),
            ref2=up("ref2"),
            trials=[TrialUpload(file=up("task"), label="Pinch", grasp_type=9)],
        )
    tasks.process_run.apply(args=[sent[-1]])
    result = session.trials.get().results.get()
    header, _ = encoding.unpack(
        alice.get(reverse("web:trial-angles", args=[result.public_id])).content
    )
    # The index DIP uses the fingertip: its angles carry the filled run (as row indices);
    # the thumb's do not.
    assert header["filled"]["dip2_flexion"] == [[GAP.start, GAP.stop]]
    assert "ip1_flexion" not in header["filled"]
    html = alice.get(reverse("web:session", args=[session.public_id])).content.decode()
    assert "1 of 29 markers had gaps" in html
    assert "6 samples filled" in html
