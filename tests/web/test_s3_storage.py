"""The S3 storage backend against a real S3 API: moto's standalone server on the loopback.

The server is started for this module on a free port and stopped by its pid. The test
process and the worker process both use ``STORAGE_BACKEND=s3`` settings (django-storages'
S3Storage with the server as endpoint): an upload stores its files as objects, a real worker
reads them and writes the results as objects, the results and the bundle are read back from
the bucket, and deleting the session removes every object of it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import uuid
import zipfile
from io import BytesIO

import pytest
from django.core.files.storage import default_storage, storages
from django.test import override_settings
from django.urls import reverse

from kinematics import pipeline
from ujiweb.labs import services as labs
from ujiweb.labs.models import Role
from ujiweb.processing.models import ProcessingRun, RunStatus, TrialResult
from ujiweb.studies import deletion
from ujiweb.studies.models import StoredFile

from .conftest import wait_for
from .faults import free_port, wait_until_listening

boto3 = pytest.importorskip("boto3")
pytest.importorskip("moto.server", reason="moto[server] is needed for the S3 tests")

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]

CREDENTIALS = {"AWS_ACCESS_KEY_ID": "testing", "AWS_SECRET_ACCESS_KEY": "testing"}
REGION = "us-east-1"


@pytest.fixture(scope="module")
def s3_endpoint(tmp_path_factory):
    """A moto S3 server of our own, on a free loopback port."""
    port = free_port()
    log = (tmp_path_factory.mktemp("moto") / "moto.log").open("wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, **CREDENTIALS},
    )
    try:
        wait_until_listening(port, timeout=60, what="moto server", proc=proc)
        yield f"http://127.0.0.1:{port}"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


@pytest.fixture
def bucket(s3_endpoint):
    """A fresh bucket, and the storage settings that point at it (test process)."""
    name = f"ujiweb-{uuid.uuid4().hex[:10]}"
    client = boto3.client(
        "s3",
        endpoint_url=s3_endpoint,
        region_name=REGION,
        aws_access_key_id=CREDENTIALS["AWS_ACCESS_KEY_ID"],
        aws_secret_access_key=CREDENTIALS["AWS_SECRET_ACCESS_KEY"],
    )
    client.create_bucket(Bucket=name)
    options = {
        "bucket_name": name,
        "endpoint_url": s3_endpoint,
        "region_name": REGION,
        "access_key": CREDENTIALS["AWS_ACCESS_KEY_ID"],
        "secret_key": CREDENTIALS["AWS_SECRET_ACCESS_KEY"],
        "location": "",
        "file_overwrite": False,
    }
    from django.conf import settings

    storages = {
        **settings.STORAGES,
        "default": {"BACKEND": "storages.backends.s3.S3Storage", "OPTIONS": options},
    }
    with override_settings(STORAGES=storages):
        yield client, name


def keys(client, name: str, prefix: str = "") -> set[str]:
    pages = client.get_paginator("list_objects_v2").paginate(Bucket=name, Prefix=prefix)
    return {obj["Key"] for page in pages for obj in page.get("Contents", [])}


def test_the_settings_select_s3_storage_from_the_environment(s3_endpoint):
    env = {**os.environ, **CREDENTIALS, "STORAGE_BACKEND": "s3"}
    env |= {"AWS_STORAGE_BUCKET_NAME": "b", "AWS_S3_ENDPOINT_URL": s3_endpoint}
    out = subprocess.run(
        [sys.executable, "-c", "from django.conf import settings; import django; "
         "django.setup(); print(settings.STORAGES['default']['BACKEND'])"],
        capture_output=True, text=True, env=env, timeout=60,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "storages.backends.s3.S3Storage"


def test_a_session_on_s3_is_uploaded_computed_downloaded_and_deleted_byte_for_byte(
    bucket, client, user, lab, submit, sim_files, start_worker, tmp_path
):
    s3, name = bucket
    assert type(storages["default"]).__name__ == "S3Storage"
    start_worker(
        STORAGE_BACKEND="s3",
        AWS_STORAGE_BUCKET_NAME=name,
        AWS_S3_ENDPOINT_URL=default_storage.endpoint_url,
        AWS_S3_REGION_NAME=REGION,
        **CREDENTIALS,
    )
    labs.add_member(lab=lab, user=user, role=Role.MANAGER)

    session = submit(user, lab)  # upload: the files go to the bucket

    uploads = StoredFile.objects.filter(session=session)
    assert keys(s3, name, f"labs/{lab.public_id}/uploads/") == set(
        uploads.values_list("file", flat=True)
    )
    assert s3.get_object(Bucket=name, Key=session.ref1.file.name)["Body"].read() == (
        sim_files.ref1.read_bytes()
    )

    run = wait_for(
        lambda: ProcessingRun.objects.filter(
            session=session, status__in=[RunStatus.SUCCEEDED, RunStatus.FAILED]
        ).first(),
        timeout=120,
        what="the worker to compute the run",
    )
    assert run.status == RunStatus.SUCCEEDED, (run.error, run.error_detail)

    # Results: the worker's objects hold what the library writes for the same files.
    captures = [pipeline.read(p, name=p.name) for p in (sim_files.ref1, sim_files.ref2)]
    task = pipeline.read(sim_files.task, name=sim_files.task.name)
    result = pipeline.process_session(*captures, [task], pipeline.ProcessOptions())
    written = {p.name: p.read_bytes() for p in pipeline.write_outputs(result, tmp_path / "lib")}
    trial_result = TrialResult.objects.select_related("mot", "trc", "angles_csv").get(run=run)
    for stored in (trial_result.mot, trial_result.trc, trial_result.angles_csv):
        body = s3.get_object(Bucket=name, Key=stored.file.name)["Body"].read()
        assert body == written[stored.original_name], stored.original_name

    # The bundle is assembled from the bucket.
    client.force_login(user)
    response = client.get(reverse("files:bundle", args=[session.public_id]))
    assert response.status_code == 200
    with zipfile.ZipFile(BytesIO(b"".join(response.streaming_content))) as z:
        mot = next(n for n in z.namelist() if n.endswith(".mot"))
        assert z.read(mot) == written[trial_result.mot.original_name]

    # Deleting the session removes every object it had, results and uploads.
    held = keys(s3, name, f"labs/{lab.public_id}/")
    assert held >= set(StoredFile.objects.filter(session=session).values_list("file", flat=True))
    plan = deletion.delete_session(user=user, session=session)
    assert plan.files == len(held)
    assert keys(s3, name, f"labs/{lab.public_id}/") == set()
