"""A version's build survives outages with no one running a command: transient errors are
retried with growing delays, lost messages are published again by the sweep, a build whose
worker disappeared is taken over, and a build that fails for good says why and can be asked
for again."""

from __future__ import annotations

import datetime as dt

import pytest
from django.test import TestCase
from django.urls import reverse
from django.utils import timezone

from tests.web.datasets.conftest import build, read
from ujiweb.datasets import services, sweep, worker
from ujiweb.datasets.models import BuildStatus, DatasetVersion
from ujiweb.datasets.tasks import build_version
from ujiweb.studies import files as storage

pytestmark = pytest.mark.django_db


@pytest.fixture
def published(monkeypatch) -> list[int]:
    """Versions whose build the sweep publishes, recorded instead of sent to the broker."""
    ids: list[int] = []
    monkeypatch.setattr(services, "enqueue_build", lambda pk, record=True: ids.append(pk))
    return ids


def age(version: DatasetVersion, seconds: float, *fields: str) -> None:
    then = timezone.now() - dt.timedelta(seconds=seconds)
    DatasetVersion.objects.filter(pk=version.pk).update(**{f: then for f in fields})


def storage_fails(monkeypatch, times: int | None, error: OSError) -> list[str]:
    """The next ``times`` (None: every) files put into the storage fail with ``error``."""
    failed: list[str] = []
    put = storage.put

    def failing(path, **kwargs):
        if times is None or len(failed) < times:
            failed.append(kwargs["name"])
            raise error
        return put(path, **kwargs)

    monkeypatch.setattr(storage, "put", failing)
    return failed


def test_a_build_whose_publish_failed_is_published_once_a_sweep_interval_has_passed(
    frozen, published, settings
):
    version = frozen["version"]  # frozen with its publish never sent
    assert DatasetVersion.objects.get(pk=version.pk).build_published_at is None
    assert sweep.sweep_builds_once() == []  # just queued: its publish may still be on its way

    age(version, settings.UJIWEB_RUN_SWEEP_SECONDS + 1, "build_queued_at")
    assert sweep.sweep_builds_once() == [version.pk]
    assert sweep.sweep_builds_once() == []  # once per period
    assert published == [version.pk]


def test_a_running_build_whose_lease_expired_is_published_again_once_per_lease(
    frozen, published, settings
):
    version = frozen["version"]
    assert isinstance(worker.claim_build(version.pk), worker.BuildClaim)
    age(version, 10 * settings.UJIWEB_RUN_SWEEP_SECONDS, "build_queued_at")
    assert sweep.sweep_builds_once() == []  # its worker renews the lease

    age(version, settings.UJIWEB_RUN_LEASE_SECONDS + 1, "build_heartbeat_at")
    assert sweep.sweep_builds_once() == [version.pk]
    assert sweep.sweep_builds_once() == []
    assert published == [version.pk]


def test_ready_and_failed_builds_are_never_published_again(frozen, published, settings):
    version = build(frozen["version"])
    age(version, settings.UJIWEB_RUN_REQUEUE_SECONDS + 1, "build_queued_at", "build_heartbeat_at")
    DatasetVersion.objects.filter(pk=version.pk).update(build_published_at=None)
    assert sweep.sweep_builds_once() == []
    DatasetVersion.objects.filter(pk=version.pk).update(build_status=BuildStatus.FAILED)
    assert sweep.sweep_builds_once() == []


def test_a_build_struck_by_a_storage_error_is_retried_and_gives_the_same_files(frozen, monkeypatch):
    first = build(frozen["version"])
    files = {f.path: read(first, f.path) for f in first.files.all()}
    DatasetVersion.objects.filter(pk=first.pk).update(build_status=BuildStatus.QUEUED)
    failed = storage_fails(monkeypatch, 1, ConnectionResetError("storage went away"))

    build_version.apply(args=[first.pk])  # the retry runs at once when applied in-process

    again = DatasetVersion.objects.get(pk=first.pk)
    assert failed and (again.build_status, again.build_error) == (BuildStatus.READY, "")
    assert {f.path: read(again, f.path) for f in again.files.all()} == files


def test_a_build_failing_past_its_retries_says_why_and_is_built_when_asked_again(
    frozen, monkeypatch, settings, client
):
    settings.UJIWEB_RUN_MAX_RETRIES = 2
    version = frozen["version"]
    failed = storage_fails(monkeypatch, None, OSError(28, "No space left on device"))

    build_version.apply(args=[version.pk])  # the retries run at once when applied in-process

    version.refresh_from_db()
    assert len(failed) == 3  # the first attempt and two retries
    assert version.build_status == BuildStatus.FAILED
    assert "3 times in a row" in version.build_error
    assert "No space left on device" in version.build_error
    assert not version.files.exists()
    client.force_login(frozen["alice"])
    page = client.get(reverse("web:dataset-version", args=[frozen["dataset"].public_id, 1]))
    assert version.build_error in page.content.decode()
    assert 'id="build"' in page.content.decode()  # the button asks for it again

    monkeypatch.undo()
    with TestCase.captureOnCommitCallbacks(execute=False) as sent:
        services.request_build(user=frozen["alice"], version=version)
    assert len(sent) == 1
    version.refresh_from_db()
    assert (version.build_status, version.build_error) == (BuildStatus.QUEUED, "")
    assert build_version.apply(args=[version.pk]).get() == "built"


def test_a_build_whose_workers_keep_disappearing_is_given_up_with_a_message(frozen, settings):
    version = frozen["version"]
    for _ in range(settings.UJIWEB_RUN_MAX_ATTEMPTS + 1):  # the first, then takeovers
        claim = worker.claim_build(version.pk)
        age(version, settings.UJIWEB_RUN_LEASE_SECONDS + 1, "build_heartbeat_at")
    assert isinstance(claim, worker.Refusal) and claim.reason == "abandoned"
    version.refresh_from_db()
    assert version.build_status == BuildStatus.FAILED
    assert "disappeared each time" in version.build_error


def test_a_stored_upload_that_changed_since_upload_stops_the_build_naming_it(frozen):
    from django.core.files.base import ContentFile
    from django.core.files.storage import default_storage

    from ujiweb.studies.models import StoredFile

    version = frozen["version"]
    run = version.pins.first().result.run
    task = run.inputs[2]
    stored = StoredFile.objects.get(public_id=task["file"])
    name = stored.file.name
    default_storage.delete(name)
    assert default_storage.save(name, ContentFile(b"not the uploaded bytes")) == name
    DatasetVersion.objects.filter(pk=version.pk).update(build_status="queued")
    assert build_version.apply(args=[version.pk]).failed()
    version.refresh_from_db()
    assert version.build_status == BuildStatus.FAILED
    assert task["name"] in version.build_error
    assert "does not match the SHA-256 recorded at upload" in version.build_error
    assert not version.files.exists()
