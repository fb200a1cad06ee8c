"""Hostile C3D uploads: refused with a 422 naming the file, nothing stored, nothing left."""

from __future__ import annotations

import random
import tempfile
from pathlib import Path

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from ujiweb.studies.models import Session, StoredFile

from .test_sessions import URL, upload_body

pytestmark = pytest.mark.django_db

PC_INT = Path(__file__).resolve().parents[2] / "data" / "c3d_org" / "sample02_pc_int.c3d"


def noise() -> bytes:
    """``02 50`` then random bytes: ezc3d sized its buffers from them (12 GB)."""
    return b"\x02\x50" + random.Random(3).randbytes(20_000)


def renamed_offset() -> bytes:
    """A good C3D with ANALOG:OFFSET renamed: ezc3d indexes it and dies of SIGSEGV."""
    return PC_INT.read_bytes().replace(b"\x06\x02OFFSET", b"\x06\x02OFFSEX")


@pytest.mark.parametrize("content", [noise, renamed_offset], ids=["noise", "renamed_offset"])
def test_a_hostile_c3d_task_is_refused_and_nothing_is_left(
    api, lab, sim_files, sent, tmp_path, monkeypatch, content
):
    staging = tmp_path / "staging"
    staging.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(staging))
    bad = SimpleUploadedFile("grasp.c3d", content(), "application/octet-stream")
    response = api.post(URL, upload_body(lab, sim_files, tasks=[bad]), format="multipart")
    assert response.status_code == 422
    [problem] = response.json()["problems"]
    assert problem["field"] == "trials.0" and problem["file"] == "grasp.c3d"
    assert problem["message"].startswith("grasp.c3d: not a readable C3D file")
    assert "re-export" in problem["message"]
    assert not Session.objects.exists() and not StoredFile.objects.exists() and sent == []
    assert list(staging.iterdir()) == []
    assert api.get(URL).status_code == 200  # the server still answers
