"""File and bundle URLs: exact bytes for the lab's members, 404 for everybody else."""

from __future__ import annotations

import datetime as dt
import io
import json
import re
import zipfile

import pytest
from django.urls import reverse

from ujiweb.labs import selectors as labs
from ujiweb.processing.bundle import bundle_name
from ujiweb.processing.tasks import process_run
from ujiweb.studies.models import Session, Subject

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
    root = f"S01_2026-03-02_{str(processed.public_id)[:8]}"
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


# --- Bundle names -------------------------------------------------------------------------------


@pytest.fixture
def same_day(user, lab, submit, sent, processed, other_sim_files):
    """A second processed session of the subject of ``processed``, on the same day."""
    second = submit(
        user, lab, subject=processed.subject, date=processed.date, files=other_sim_files
    )
    process_run.apply(args=[sent[-1]])
    return processed, second


def test_two_sessions_of_one_subject_on_one_day_download_under_two_names(client, user, same_day):
    client.force_login(user)
    headers = set()
    for session in same_day:
        expected = f"S01_2026-03-02_{str(session.public_id)[:8]}.zip"
        for url in (
            reverse("files:bundle", args=[session.public_id]),
            reverse("files:run-bundle", args=[session.runs.get().public_id]),
        ):
            response = client.get(url)
            assert response["Content-Disposition"] == f'attachment; filename="{expected}"', url
            folders = {
                n.split("/")[0] for n in zipfile.ZipFile(io.BytesIO(body(response))).namelist()
            }
            assert folders == {expected.removesuffix(".zip")}, url
            headers.add(response["Content-Disposition"])
    assert len(headers) == 2


@pytest.mark.parametrize(
    "code",
    ["S01", "P 07/left", "Ñandú-3", "CON", "con.1", '  ..a:b*c?<d>|e\\f"g  ', "ü" * 64],
)
def test_a_bundle_name_is_safe_on_every_operating_system(code):
    session = Session(subject=Subject(code=code), date=dt.date(2026, 3, 2))
    name = bundle_name(session) + ".zip"
    assert re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_-]*_2026-03-02_[0-9a-f]{8}\.zip", name), name
    assert name.endswith(f"_{str(session.public_id)[:8]}.zip")
    assert len(name) < 100


def test_a_downloaded_bundle_passes_opensim_inverse_kinematics_zipped_and_unzipped(
    client, user, lab, submit, sent, tmp_path, capsys
):
    pytest.importorskip("opensim")
    from kinematics import cli

    from .conftest import write_sim

    files = write_sim(tmp_path / "sim", seed=4, duration_s=0.1, axial=False)
    session = submit(user, lab, code="S03", files=files)
    process_run.apply(args=[session.runs.get().pk])
    client.force_login(user)
    response = client.get(reverse("files:bundle", args=[session.public_id]))
    archive = tmp_path / response["Content-Disposition"].split('"')[1]
    archive.write_bytes(body(response))
    root = bundle_name(session)
    with zipfile.ZipFile(archive) as z:
        assert f"{root}/ik/grasp_ik_setup.xml" in z.namelist()
        meta = json.loads(z.read(f"{root}/metadata.json"))
        assert meta["trials"][0]["files"]["ik_setup"] == "ik/grasp_ik_setup.xml"
        assert "opensim-cmd run-tool" in z.read(f"{root}/README.txt").decode()
        z.extractall(tmp_path / "unzipped")
    for path in (archive, tmp_path / "unzipped" / root):
        assert cli.main(["validate-opensim", str(path), "--ik"]) == 0, capsys.readouterr().out
        text = capsys.readouterr().out
        assert "grasp: 10 frames, 29 markers, in the lab: RMS 0.00" in text
        assert "OpenSim IK, 10 frames" in text and "largest IK difference" in text
    # Nothing was written beside the user's files.
    assert not list((tmp_path / "unzipped" / root / "ik").glob("*.mot"))
