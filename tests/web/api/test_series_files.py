"""A trial's whole angle series is built once per form and served from the stored file: the
same bytes as built from the result, an ETag answered 304, new files for a re-run, none left
after the session's deletion."""

from __future__ import annotations

import gzip

import pytest
from django.core.files.storage import default_storage
from django.db import IntegrityError, connection

from ujiweb.audit.models import AuditAction, AuditEvent
from ujiweb.labs import services as labs
from ujiweb.labs.models import Role
from ujiweb.processing import selectors
from ujiweb.processing.models import SeriesFile, SeriesForm
from ujiweb.processing.series import formats
from ujiweb.processing.series import services as series
from ujiweb.processing.tasks import process_run
from ujiweb.studies import deletion
from ujiweb.studies import services as studies

pytestmark = pytest.mark.django_db

FORMATS = ["json", "csv", "arrow", "parquet"]


@pytest.fixture
def trial(processed):
    return processed.trials.get()


def url_of(trial) -> str:
    return f"/api/v1/trials/{trial.public_id}/angles/"


def built_now(user, result, fmt: str) -> bytes:
    """The form as the code builds it from the stored angle table, nothing kept."""
    columns = selectors.angle_columns(user, result)
    return formats.build(SeriesForm(fmt), columns, series.meta_of(result))


@pytest.mark.parametrize("fmt", FORMATS)
def test_the_stored_file_holds_exactly_the_bytes_built_from_the_result(api, user, trial, fmt):
    result = trial.results.get()
    first = api.get(url_of(trial), {"format": fmt}, HTTP_ACCEPT_ENCODING="identity")
    again = api.get(url_of(trial), {"format": fmt}, HTTP_ACCEPT_ENCODING="identity")
    assert first.status_code == again.status_code == 200
    body = first.getvalue()
    assert body == again.getvalue() == built_now(user, result, fmt)
    stored = SeriesFile.objects.get(result=result, form=fmt)
    assert stored.size == len(body) and stored.angles == len(result.summaries.all())
    assert first["ETag"] == again["ETag"] == f'"{stored.sha256}"'


@pytest.mark.parametrize("fmt", ["json", "csv"])
def test_the_gzipped_file_unpacks_to_the_plain_one(api, trial, fmt):
    packed = api.get(url_of(trial), {"format": fmt}, HTTP_ACCEPT_ENCODING="gzip")
    plain = api.get(url_of(trial), {"format": fmt}, HTTP_ACCEPT_ENCODING="identity")
    assert packed["Content-Encoding"] == "gzip" and "Content-Encoding" not in plain
    packed_body = packed.getvalue()
    assert gzip.decompress(packed_body) == plain.getvalue()
    assert int(packed["Content-Length"]) == len(packed_body)
    assert packed["ETag"] != plain["ETag"]  # two representations
    assert SeriesFile.objects.filter(form__in=[fmt, f"{fmt}.gz"]).count() == 2
    assert not SeriesFile.objects.exclude(form__in=[fmt, f"{fmt}.gz"]).exists()


def test_a_request_naming_the_etag_gets_304_without_a_body_or_an_audit_record(api, trial):
    first = api.get(url_of(trial), {"format": "arrow"})
    first.getvalue()
    exports = AuditEvent.objects.filter(action=AuditAction.ANGLES_EXPORTED)
    assert exports.count() == 1
    assert first["Cache-Control"] == "private, no-cache"  # the newest result may change

    unchanged = api.get(url_of(trial), {"format": "arrow"}, HTTP_IF_NONE_MATCH=first["ETag"])
    assert unchanged.status_code == 304 and unchanged.content == b""
    assert unchanged["ETag"] == first["ETag"] and unchanged["Cache-Control"] == "private, no-cache"
    assert exports.count() == 1

    other = api.get(url_of(trial), {"format": "arrow"}, HTTP_IF_NONE_MATCH='"something else"')
    assert other.status_code == 200 and other.getvalue() and exports.count() == 2


def test_an_answer_pinned_to_a_run_is_checked_with_the_server_too(api, trial):
    # Its bytes never change, but the reader's right to them can end: never kept unchecked.
    run = trial.results.get().run
    response = api.get(url_of(trial), {"format": "parquet", "run": str(run.public_id)})
    assert response["Cache-Control"] == "private, no-cache"


def test_a_rerun_is_served_from_new_files_and_the_earlier_run_keeps_its_own(
    api, user, processed, trial
):
    first = api.get(url_of(trial), {"format": "json"})
    old_body = first.getvalue()
    old_run = processed.runs.get()
    rerun = studies.reprocess_session(user=user, session=processed)
    process_run.apply(args=[rerun.pk])

    newest = api.get(url_of(trial), {"format": "json"}, HTTP_IF_NONE_MATCH=first["ETag"])
    assert newest.status_code == 200, "the old ETag no longer matches"
    new_result = trial.results.get(run=rerun)
    assert newest.getvalue() == built_now(user, new_result, "json") != old_body
    pinned = api.get(url_of(trial), {"format": "json", "run": str(old_run.public_id)})
    assert pinned.getvalue() == old_body
    names = set(SeriesFile.objects.filter(form="json").values_list("file", flat=True))
    runs = {name.split("/runs/")[1].split("/")[0] for name in names}
    assert runs == {str(old_run.public_id), str(rerun.public_id)}  # each in its run's folder


def test_files_built_by_an_earlier_version_of_the_forms_are_built_again(
    api, user, trial, monkeypatch
):
    api.get(url_of(trial), {"format": "csv"}).getvalue()
    monkeypatch.setattr(formats, "VERSION", formats.VERSION + 1)
    again = api.get(url_of(trial), {"format": "csv"})
    assert again.getvalue() == built_now(user, trial.results.get(), "csv")
    versions = SeriesFile.objects.filter(form="csv").values_list("version", flat=True)
    assert sorted(versions) == [formats.VERSION - 1, formats.VERSION]


def test_deleting_the_session_removes_its_stored_series(
    api, user, lab, processed, trial, django_capture_on_commit_callbacks
):
    for fmt in FORMATS:
        api.get(url_of(trial), {"format": fmt}, HTTP_ACCEPT_ENCODING="gzip").getvalue()
    names = list(SeriesFile.objects.values_list("file", flat=True))
    assert len(names) == 6 and all(default_storage.exists(n) for n in names)

    labs.add_member(lab=lab, user=user, role=Role.MANAGER)
    with django_capture_on_commit_callbacks(execute=True):
        deletion.delete_session(user=user, session=processed)

    assert not SeriesFile.objects.exists()
    assert not any(default_storage.exists(n) for n in names)


def test_a_form_two_requests_stored_at_once_keeps_one_file(user, trial):
    result = trial.results.get()
    kept = series.whole_series(user=user, result=result, form=SeriesForm.ARROW)
    body = built_now(user, result, "arrow")
    # What a second request that built the form at the same time stores: its row is refused
    # by the unique constraint, and its bytes go.
    late = series._store(result, kept.angles, SeriesForm.ARROW, body)
    assert late.pk == kept.pk and late.file.name == kept.file.name
    folder = kept.file.name.rsplit("/", 1)[0]
    assert default_storage.listdir(folder)[1] == [kept.file.name.rsplit("/", 1)[1]]


def test_a_stored_file_gone_missing_is_built_again(api, user, trial):
    result = trial.results.get()
    first = api.get(url_of(trial), {"format": "json"}, HTTP_ACCEPT_ENCODING="identity")
    kept = SeriesFile.objects.get(result=result, form="json")
    default_storage.delete(kept.file.name)  # a storage restored without the series folders
    again = api.get(url_of(trial), {"format": "json"}, HTTP_ACCEPT_ENCODING="identity")
    assert again.status_code == 200 and again.getvalue() == first.getvalue()
    assert again["ETag"] == first["ETag"]
    assert default_storage.exists(SeriesFile.objects.get(result=result, form="json").file.name)
    # The JSON is shown, not saved under the storage's file name.
    assert "Content-Disposition" not in again


def test_bytes_whose_row_cannot_be_written_are_removed(user, trial):
    result = trial.results.get()
    body = built_now(user, result, "arrow")
    # The session deleted while its series was being built: the result's row is gone, and
    # the row's reference is checked at once (as outside this test's transaction).
    type(result).objects.filter(pk=result.pk).delete()
    with connection.cursor() as cursor:
        cursor.execute("SET CONSTRAINTS ALL IMMEDIATE")
    with pytest.raises(IntegrityError):
        series._store(result, 1, SeriesForm.ARROW, body)
    folder = f"runs/{result.run.public_id}/series/{result.public_id}"
    assert not any(folder in name for name in _stored_names())


def _stored_names() -> list[str]:
    found, stack = [], [""]
    while stack:
        here = stack.pop()
        dirs, names = default_storage.listdir(here)
        found += [f"{here}/{n}".lstrip("/") for n in names]
        stack += [f"{here}/{d}".lstrip("/") for d in dirs]
    return found
