"""A version's files built with the S3 storage backend (moto's server, the fixtures of
tests/web/test_s3_storage.py) are the bytes of the same build on the local file system, and
the page and the API download them from the bucket byte for byte."""

from __future__ import annotations

import pytest
from django.test import Client
from django.urls import reverse

from tests.web.datasets.conftest import build, read
from ujiweb.datasets.models import BuildStatus, DatasetVersion
from ujiweb.datasets.tasks import build_version
from ujiweb.studies.models import StoredFile

from ..test_s3_storage import bucket, keys, s3_endpoint  # noqa: F401  (fixtures)

pytestmark = [pytest.mark.integration, pytest.mark.django_db]


@pytest.fixture
def built_locally(frozen, media_root) -> dict:
    """Version 1 built on the local file system: its files' bytes by path, and every stored
    upload and result as bytes by storage name (set up before the bucket is the storage)."""
    version = build(frozen["version"])
    stored = {
        f.file.name: (media_root / f.file.name).read_bytes() for f in StoredFile.objects.all()
    }
    return {**frozen, "files": {f.path: read(version, f.path) for f in version.files.all()},
            "stored": stored}  # fmt: skip


def test_a_version_built_on_s3_is_downloaded_as_the_bytes_of_the_local_build(
    built_locally,
    bucket,  # noqa: F811
):
    s3, name = bucket
    for key, data in built_locally["stored"].items():  # the uploads and results, now in S3
        s3.put_object(Bucket=name, Key=key, Body=data)
    version = built_locally["version"]
    DatasetVersion.objects.filter(pk=version.pk).update(build_status=BuildStatus.QUEUED)

    assert build_version.apply(args=[version.pk]).get() == "built"

    version.refresh_from_db()
    stored = {f.path: f.file.name for f in version.files.all()}
    assert set(stored) == set(built_locally["files"])
    assert set(stored.values()) <= keys(s3, name, f"labs/{built_locally['lab_a'].public_id}/")
    for path, key in stored.items():
        body = s3.get_object(Bucket=name, Key=key)["Body"].read()
        assert body == built_locally["files"][path], path
    web = Client()
    web.force_login(built_locally["alice"])
    api = built_locally["api"]["alice"]
    dataset = built_locally["dataset"].public_id
    listing = api.get(f"/api/v1/datasets/{dataset}/versions/1/files/").json()["files"]
    assert {row["path"] for row in listing} == set(stored)
    for row in listing:
        page = web.get(reverse("web:dataset-version-file", args=[dataset, 1, row["path"]]))
        through_api = api.get(f"/api/v1/datasets/{dataset}/versions/1/files/{row['path']}")
        for response in (page, through_api):
            assert response.status_code == 200, row["path"]
            body = b"".join(response.streaming_content)
            assert body == built_locally["files"][row["path"]], row["path"]
        assert row["size"] == len(body)
