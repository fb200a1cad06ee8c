"""Storing files byte for byte, and staging them where the kinematics readers can open them.

An upload is written to temporary disk once: a file Django received into a temporary file
(``ujiweb.uploads.StagingUploadHandler``, which hashed it on the way) is linked into the
staging folder; a file held in memory is written there while its size and SHA-256 are
computed. Only when every file of a session passes the checks is it copied, unchanged, to
the storage backend under ``labs/<lab>/uploads/<file>/<name>``.
"""

from __future__ import annotations

import hashlib
import mimetypes
import os
import re
import shutil
import tempfile
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from django.core.files import File
from django.core.files.base import ContentFile
from django.core.files.storage import default_storage

from ujiweb.labs.models import Lab
from ujiweb.studies.models import FileKind, StoredFile

CHUNK = 1024 * 1024


@dataclass(frozen=True)
class StagedFile:
    """An upload copied to a local temporary path."""

    name: str  # the name the user gave the file
    path: Path
    size: int
    sha256: str


def safe_name(name: str) -> str:
    """A file name safe on every storage backend, keeping the extension."""
    base = Path(name).name or "file"
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "_", base).strip("._") or "file"
    return cleaned[:150]


def stage(upload: File, directory: Path, *, prefix: str) -> StagedFile:
    """Put ``upload`` in ``directory``: linked when it already is a hashed temporary file
    on this disk, else streamed there and hashed on the way.

    A file the upload handler did not keep (over the size limit) is staged empty with the
    size received, for the check to refuse.
    """
    name = Path(upload.name or "file").name
    path = directory / f"{prefix}__{safe_name(name)}"
    if getattr(upload, "over_limit", False):
        path.touch()
        return StagedFile(name=name, path=path, size=upload.size or 0, sha256="")
    received = _received_on_disk(upload)
    if received is not None:
        try:
            os.link(received, path)
        except OSError:  # another file system (FILE_UPLOAD_TEMP_DIR elsewhere): copy
            pass
        else:
            return StagedFile(name=name, path=path, size=upload.size, sha256=upload.sha256)
    digest = hashlib.sha256()
    size = 0
    if hasattr(upload, "seek"):
        try:
            upload.seek(0)
        except (OSError, ValueError):
            pass
    with path.open("wb") as out:
        for chunk in upload.chunks(CHUNK):
            digest.update(chunk)
            size += len(chunk)
            out.write(chunk)
    return StagedFile(name=name, path=path, size=size, sha256=digest.hexdigest())


def _received_on_disk(upload: File) -> str | None:
    """The temporary path of an upload the handler wrote and hashed, else ``None``."""
    if getattr(upload, "sha256", None) is None or not hasattr(upload, "temporary_file_path"):
        return None
    return upload.temporary_file_path()


@contextmanager
def staging_dir() -> Iterator[Path]:
    """A temporary folder removed on exit; named after this process, so that the folder of a
    killed process can be told apart and removed (``ujiweb.processing.scratch``)."""
    path = Path(tempfile.mkdtemp(prefix=f"ujiweb-{os.getpid()}-"))
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


def digest_of(path: Path) -> tuple[int, str]:
    """``(size, SHA-256 hex)`` of a local file."""
    digest = hashlib.sha256()
    size = 0
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(CHUNK), b""):
            digest.update(chunk)
            size += len(chunk)
    return size, digest.hexdigest()


def put(path: Path, *, lab: Lab, folder: str, name: str) -> str:
    """Copy a local file to ``labs/<lab>/<folder>/<name>`` in the storage backend.

    Returns the name the backend chose (it never overwrites: a taken name gets a suffix).
    """
    target = f"labs/{lab.public_id}/{folder}/{safe_name(name)}"
    with path.open("rb") as f:
        return default_storage.save(target, File(f))


def put_bytes(body: bytes, *, lab: Lab, folder: str, name: str) -> str:
    """:func:`put` for bytes in memory."""
    target = f"labs/{lab.public_id}/{folder}/{safe_name(name)}"
    return default_storage.save(target, ContentFile(body))


def store_path(
    path: Path,
    *,
    lab: Lab,
    kind: str,
    name: str,
    folder: str,
    created_by=None,
    parse_summary: dict | None = None,
    sha256: str | None = None,
    own_folder: bool = False,
    session=None,
) -> StoredFile:
    """Copy a local file to the storage backend under ``labs/<lab>/<folder>/`` and record it.

    With ``own_folder`` the file goes to ``<folder>/<its public id>/`` so that two uploads
    of one name never collide. The caller owns the transaction: the row is written in the
    caller's, the bytes are not transactional (an aborted transaction leaves an unreferenced
    file, never a row without bytes).
    """
    if sha256 is None:
        size, sha256 = digest_of(path)
    else:
        size = path.stat().st_size
    public_id = uuid.uuid4()
    if own_folder:
        folder = f"{folder}/{public_id}"
    saved = put(path, lab=lab, folder=folder, name=name)
    return StoredFile.objects.create(
        public_id=public_id,
        lab=lab,
        session=session,
        kind=FileKind(kind),
        file=saved,
        original_name=name,
        size=size,
        sha256=sha256,
        content_type=content_type_of(name),
        parse_summary=parse_summary or {},
        created_by=created_by,
    )


def content_type_of(name: str) -> str:
    if name.endswith((".mot", ".trc", ".osim")):
        return "text/plain" if not name.endswith(".osim") else "application/xml"
    return mimetypes.guess_type(name)[0] or "application/octet-stream"


def fetch(stored: StoredFile, directory: Path, *, prefix: str) -> Path:
    """Copy a stored file to ``directory`` (a worker reads its inputs from local paths)."""
    path = directory / f"{prefix}__{safe_name(stored.original_name)}"
    with stored.file.open("rb") as src, path.open("wb") as out:
        shutil.copyfileobj(src, out, CHUNK)
    return path


class NotAsUploaded(ValueError):
    """A stored upload whose bytes are missing or differ from those recorded at upload."""


def fetch_input(stored: StoredFile | None, item: dict, directory: Path, *, prefix: str) -> Path:
    """Copy the upload that a run's input ``item`` (its ``name`` and ``sha256``) names to
    ``directory``, checked against the SHA-256 recorded at upload; ``NotAsUploaded`` says
    what is wrong in the user's words."""
    if stored is None:
        raise NotAsUploaded(f"{item['name']} is no longer stored; upload it again.")
    path = fetch(stored, directory, prefix=prefix)
    _, sha = digest_of(path)
    if sha != item["sha256"]:
        raise NotAsUploaded(
            f"{item['name']}: the stored copy does not match the SHA-256 recorded at upload "
            f"({item['sha256'][:12]}…, found {sha[:12]}…); upload the file again."
        )
    return path


def delete_quietly(names: list[str]) -> None:
    """Remove stored bytes whose rows were never committed."""
    for name in names:
        try:
            default_storage.delete(name)
        except OSError:
            pass


def delete_tree(prefix: str) -> int:
    """Delete every stored file under ``prefix`` (a folder); returns how many went.

    Best effort: a file that cannot be listed or removed stays (it is only unreferenced).
    """
    try:
        dirs, names = default_storage.listdir(prefix)
    except (FileNotFoundError, NotADirectoryError):
        return 0
    count = 0
    for name in names:
        try:
            default_storage.delete(f"{prefix}/{name}")
            count += 1
        except OSError:
            pass
    for d in dirs:
        count += delete_tree(f"{prefix}/{d}")
    return count


def delete_stored(names: list[str], folders: list[str]) -> int:
    """Delete stored files by name, then whatever is left under ``folders``; returns how many.

    Best effort like :func:`delete_tree`. On a local file system the emptied folders go too,
    so nothing of a deleted session stays behind, not even its directory names.
    """
    count = 0
    for name in names:
        try:
            if default_storage.exists(name):
                default_storage.delete(name)
                count += 1
        except OSError:
            pass
    for folder in folders:
        count += delete_tree(folder)
        _remove_empty_dirs(folder)
    return count


def _remove_empty_dirs(prefix: str) -> None:
    try:
        root = Path(default_storage.path(prefix))
    except NotImplementedError:  # object storage has no directories
        return
    if not root.is_dir():
        return
    for path in sorted((p for p in root.rglob("*") if p.is_dir()), reverse=True):
        try:
            path.rmdir()
        except OSError:
            pass
    try:
        root.rmdir()
    except OSError:
        pass
