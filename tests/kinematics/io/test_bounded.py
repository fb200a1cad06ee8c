"""Reading in a child process: crashes and limits become refusals naming the file."""

from __future__ import annotations

import resource
import tempfile
from pathlib import Path

import numpy as np
import pytest
from c3d_crafting import PC_INT, random_c3d, replaced

from kinematics.errors import KinematicsInputError
from kinematics.io import read_c3d, read_capture, read_untrusted
from kinematics.io.bounded import ReadLimits, read_capture_bounded

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[1] / "data"


@pytest.fixture
def clean_dirs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """An empty temporary folder and an empty working folder, checked empty afterwards."""
    tmp, cwd = tmp_path / "tmp", tmp_path / "cwd"
    tmp.mkdir()
    cwd.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("PYTHONPATH", str(HERE))  # the child imports child_readers
    return tmp, cwd


def assert_nothing_left(dirs: tuple[Path, Path]) -> None:
    for folder in dirs:
        assert list(folder.iterdir()) == []  # no temporary file, no core dump


def test_it_reads_the_same_capture_as_in_process() -> None:
    path = DATA / "c3d" / "pyCGM_Movement_trial.c3d"
    child, here = read_capture_bounded(path, name="trial.c3d"), read_capture(path, name="trial.c3d")
    assert (child.source, child.format, child.rate_hz, child.units) == (
        here.source,
        here.format,
        here.rate_hz,
        here.units,
    )
    np.testing.assert_array_equal(child.frames, here.frames)
    for a, b in zip(
        (*child.markers, *child.model_outputs), (*here.markers, *here.model_outputs), strict=True
    ):
        assert (a.label, a.name, a.subject, a.units) == (b.label, b.name, b.subject, b.units)
        np.testing.assert_array_equal(a.values, b.values)


def test_a_refusal_in_the_child_is_the_readers_message(clean_dirs: tuple[Path, Path]) -> None:
    path = random_c3d(clean_dirs[1].parent / "noise.c3d")
    with pytest.raises(KinematicsInputError, match=r"^upload\.c3d: not a readable C3D file"):
        read_capture_bounded(path, name="upload.c3d")
    assert_nothing_left(clean_dirs)


def test_a_real_segfault_of_ezc3d_becomes_a_refusal_naming_the_file(
    clean_dirs: tuple[Path, Path],
) -> None:
    # ANALOG:OFFSET renamed: ezc3d indexes the missing parameter and dies of SIGSEGV
    path = replaced(clean_dirs[1].parent / "x.c3d", b"\x06\x02OFFSET", b"\x06\x02OFFSEX")
    with pytest.raises(KinematicsInputError, match=r"^walk\.c3d: the reader crashed .*SIGSEGV"):
        read_capture_bounded(path, name="walk.c3d", reader="child_readers:ezc3d_unchecked")
    assert_nothing_left(clean_dirs)
    # the library's own checks refuse the same file before ezc3d sees it
    with pytest.raises(KinematicsInputError, match="ANALOG:OFFSET gives no values"):
        read_c3d(path)


def test_a_crash_of_the_child_becomes_a_refusal(clean_dirs: tuple[Path, Path]) -> None:
    with pytest.raises(KinematicsInputError, match=r"^a\.c3d: the reader crashed"):
        read_capture_bounded(PC_INT, name="a.c3d", reader="child_readers:segfault")
    assert_nothing_left(clean_dirs)


def test_memory_past_the_limit_becomes_a_refusal(clean_dirs: tuple[Path, Path]) -> None:
    limits = ReadLimits(memory_bytes=256 << 20)
    with pytest.raises(KinematicsInputError, match=r"^a\.c3d: .* needs more than 256 MiB"):
        read_capture_bounded(PC_INT, name="a.c3d", limits=limits, reader="child_readers:allocate")
    assert_nothing_left(clean_dirs)


def test_cpu_time_past_the_limit_becomes_a_refusal(clean_dirs: tuple[Path, Path]) -> None:
    limits = ReadLimits(cpu_seconds=1)
    with pytest.raises(KinematicsInputError, match=r"^a\.c3d: .* more than 1 s of CPU"):
        read_capture_bounded(PC_INT, name="a.c3d", limits=limits, reader="child_readers:spin")
    assert_nothing_left(clean_dirs)


def test_output_past_the_limit_becomes_a_refusal(clean_dirs: tuple[Path, Path]) -> None:
    limits = ReadLimits(output_bytes=256 << 10)  # 51 markers x 580 frames: 710 kB of float64
    path = DATA / "c3d" / "pyomeca_markers_analogs.c3d"
    with pytest.raises(KinematicsInputError, match=r"^p\.c3d: .* exceed 0.25 MiB once read"):
        read_capture_bounded(path, name="p.c3d", limits=limits)
    assert_nothing_left(clean_dirs)


def test_hostile_c3d_uploads_are_refused_within_bounded_memory(
    clean_dirs: tuple[Path, Path],
) -> None:
    folder = clean_dirs[1].parent
    hostile = [random_c3d(folder / f"noise{seed}.c3d", seed=seed) for seed in range(5)]
    hostile += [
        replaced(folder / "offset.c3d", b"\x06\x02OFFSET", b"\x06\x02OFFSEX"),
        replaced(folder / "labels.c3d", b"\x06\x01LABELS", b"\x06\x01LABELZ"),
        replaced(folder / "frames.c3d", PC_INT.read_bytes()[6:10], b"\x01\x00\xff\xff"),
    ]
    for path in hostile:
        try:
            read_untrusted(path, name=f"up_{path.name}")
        except KinematicsInputError as exc:
            message = str(exc)
            assert message.startswith(f"up_{path.name}: ") and "\n" not in message
            assert "re-export" in message
    assert_nothing_left(clean_dirs)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    assert peak < ReadLimits().memory_bytes + (512 << 20)
