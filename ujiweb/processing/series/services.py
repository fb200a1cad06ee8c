"""A result's whole angle series in each form, built on its first request and kept.

A trial result never changes (a re-run makes a new result with a new id), so the bytes
built for the first request of a form are those of every later one: they are stored in the
run's folder (``labs/<lab>/runs/<run>/series/<result>/``) and recorded as a
:class:`~ujiweb.processing.models.SeriesFile` with their size and SHA-256, and later requests
are answered from the file. A 60,000-frame trial's JSON takes about 0.15 s of CPU to build;
serving the stored file takes a database query. Text forms are also kept gzipped (level
:data:`GZIP_LEVEL`, paid once, on the first request that accepts gzip).

The stored bytes are exactly those :func:`formats.build` returns for the result, so every
export of a run keeps giving the same numbers. The session's deletion removes the run's
folder and with it these files; the rows go with their results.

Two first requests at once both build; the row's unique constraint keeps one, and the other
request removes its own bytes and answers with the kept file. Readers find a file only
through its row, written after the bytes, so no request sees a file half written.
"""

from __future__ import annotations

import gzip
import hashlib

from django.core.files.storage import default_storage

from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.processing import selectors
from ujiweb.processing.models import SeriesFile, SeriesForm, TrialResult
from ujiweb.processing.series import formats
from ujiweb.studies import files

#: gzip level of the kept text forms: level 6 makes a 60,000-frame JSON a fifth smaller than
#: level 1 (3.9 against 5.0 MB) for a few seconds of CPU, once; unpacking takes no longer.
GZIP_LEVEL = 6
SUFFIX = {
    SeriesForm.JSON: "json",
    SeriesForm.JSON_GZIP: "json.gz",
    SeriesForm.CSV: "csv",
    SeriesForm.CSV_GZIP: "csv.gz",
    SeriesForm.ARROW: "arrow",
    SeriesForm.PARQUET: "parquet",
}


def meta_of(result: TrialResult) -> dict:
    """The ids every form carries (the JSON's first keys, the binary forms' metadata)."""
    return {
        "result": str(result.public_id),
        "trial": str(result.trial.public_id),
        "run": str(result.run.public_id),
    }


def whole_series(*, user, result: TrialResult, form: SeriesForm) -> SeriesFile:
    """The stored file of ``result``'s every angle in ``form``, built now if it is not yet.

    A gzipped form is made from the stored plain one (built first if need be), so each
    request pays for the form it asks for only.
    """
    policy.require(user, Action.VIEW, result)
    kept = SeriesFile.objects.filter(result=result, form=form, version=formats.VERSION).first()
    if kept is not None:
        if default_storage.exists(kept.file.name):
            return kept
        # Its bytes went missing (a storage restored without them): built again below.
        kept.delete()
    plain = next((p for p, z in formats.GZIPPED.items() if z == form), None)
    if plain is not None:
        source = whole_series(user=user, result=result, form=plain)
        with source.file.open("rb") as f:
            body = gzip.compress(f.read(), compresslevel=GZIP_LEVEL, mtime=0)
        return _store(result, source.angles, form, body)
    columns = selectors.angle_columns(user, result)
    body = formats.build(form, columns, meta_of(result))
    return _store(result, len(columns.names), form, body)


def _store(result: TrialResult, angles: int, form: SeriesForm, body: bytes) -> SeriesFile:
    """Store ``body`` and its row; when another request stored the form first, its file is
    kept and this request's bytes are removed."""
    name = files.put_bytes(
        body,
        lab=result.angles.lab,
        folder=f"runs/{result.run.public_id}/series/{result.public_id}",
        name=f"angles.v{formats.VERSION}.{SUFFIX[form]}",
    )
    row = SeriesFile(
        result=result,
        form=form,
        version=formats.VERSION,
        angles=angles,
        file=name,
        size=len(body),
        sha256=hashlib.sha256(body).hexdigest(),
    )
    try:
        SeriesFile.objects.bulk_create([row], ignore_conflicts=True)  # one query, no savepoint
        kept = SeriesFile.objects.get(result=result, form=form, version=formats.VERSION)
    except BaseException:
        # E.g. the session was deleted meanwhile: no row will ever name these bytes.
        default_storage.delete(name)
        raise
    if kept.file.name != name:
        default_storage.delete(name)
    return kept
