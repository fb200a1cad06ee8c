"""File and bundle URLs: exact bytes for the lab's members, 404 for everybody else."""

from __future__ import annotations

import io
import json
import zipfile

import pytest
from django.urls import reverse

from ujiweb.labs import selectors as labs
from ujiweb.processing.tasks import process_run

pytestmark = pytest.mark.django_db


@pytest.fixture
def processed(user, lab, submit, sent):
    session = submit(user, lab, code="S01", protocol="SHAP")
    process_run.apply(args=[session.runs.get().pk])
    return session


def file_urls(session) -> dict[str, str]:
    """Every downloadable URL of a processed session."""
    run = session.runs.get()
    result = run.trial_results.get()
    stored = {
        "ref1": session.ref1,
        "ref2": session.ref2,
        "task": session.trials.get().file,
        "mot": result.mot,
        "trc": result.trc,
        "angles_csv": result.angles_csv,
        "angles": result.angles,
        "report": run.report,
    }
    if run.model_file is not None:
        stored["model"] = run.model_file
    urls = {k: reverse("files:download", args=[f.public_id]) for k, f in stored.items()}
    urls["run bundle"] = reverse("files:run-bundle", args=[run.public_id])
    urls["session bundle"] = reverse("files:bundle", args=[session.public_id])
    return urls


def body(response) -> bytes:
    return b"".join(response.streaming_content)


def test_a_member_downloads_each_file_exactly_as_stored(client, user, processed, sim_files):
    client.force_login(user)
    response = client.get(reverse("files:download", args=[processed.ref1.public_id]))
    assert response.status_code == 200
    assert body(response) == sim_files.ref1.read_bytes()
    assert response["Content-Disposition"] == 'attachment; filename="ref1.csv"'

    mot = processed.runs.get().trial_results.get().mot
    response = client.get(reverse("files:download", args=[mot.public_id]))
    with mot.file.open("rb") as f:
        assert body(response) == f.read()
    assert "grasp.mot" in response["Content-Disposition"]


def test_every_file_url_of_another_lab_is_a_404(client, processed, stranger):
    client.force_login(stranger)
    for what, url in file_urls(processed).items():
        assert client.get(url).status_code == 404, what


def test_every_file_url_of_the_lab_works_for_a_member(client, user, processed):
    client.force_login(user)
    for what, url in file_urls(processed).items():
        assert client.get(url).status_code == 200, what


def test_an_anonymous_visitor_is_sent_to_log_in(client, processed):
    for what, url in file_urls(processed).items():
        response = client.get(url)
        assert response.status_code == 302, what
        assert response["Location"].startswith("/accounts/login/")


def test_an_unknown_file_is_a_404(client, user, processed):
    client.force_login(user)
    assert client.get("/files/00000000-0000-0000-0000-000000000000/").status_code == 404


def test_the_bundle_holds_model_motions_markers_angles_report_metadata_and_readme(
    client, user, processed
):
    client.force_login(user)
    response = client.get(reverse("files:bundle", args=[processed.public_id]))
    assert response.status_code == 200
    assert response["Content-Type"] == "application/zip"
    z = zipfile.ZipFile(io.BytesIO(body(response)))
    names = set(z.namelist())
    root = "S01_2026-03-02"
    assert {
        f"{root}/README.txt",
        f"{root}/metadata.json",
        f"{root}/qc_report.json",
        f"{root}/motions/grasp.mot",
        f"{root}/markers/grasp.trc",
        f"{root}/angles/grasp_angles.csv",
    } <= names
    run = processed.runs.get()
    assert (f"{root}/model.osim" in names) == (run.model_file is not None)

    meta = json.loads(z.read(f"{root}/metadata.json"))
    assert meta["subject"]["code"] == "S01" and "name" not in meta["subject"]
    assert meta["session"]["protocol"] == "SHAP"
    assert meta["trials"][0]["label"] == "Cylinder grasp"
    assert meta["trials"][0]["grasp_type"] == 1
    assert meta["run"]["parameters"] == run.parameters
    assert meta["run"]["code_version"] == run.code_version
    readme = z.read(f"{root}/README.txt").decode()
    assert "UJI-Hand" in readme and "Sancho-Bru" in readme and "Vicon Upper Limb" in readme

    with run.trial_results.get().mot.file.open("rb") as f:
        assert z.read(f"{root}/motions/grasp.mot") == f.read()


def test_a_session_without_results_has_no_bundle(client, user, lab, submit, sent):
    session = submit(user, lab, code="S02")
    client.force_login(user)
    assert client.get(reverse("files:bundle", args=[session.public_id])).status_code == 404
    run = session.runs.get()
    assert client.get(reverse("files:run-bundle", args=[run.public_id])).status_code == 404


def test_a_viewer_of_the_lab_may_download(client, make_user, lab, processed):
    from ujiweb.labs import services

    viewer = make_user("victor")
    services.add_member(lab=lab, user=viewer, role="viewer")
    client.force_login(viewer)
    assert client.get(reverse("files:bundle", args=[processed.public_id])).status_code == 200
    assert labs.role_in(viewer, lab) == "viewer"
