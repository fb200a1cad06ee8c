"""Sample C3D files from c3d.org and from other projects: read alike, or refused in a line.

Expected counts are those the samples' own documentation gives (the ``readme`` of each
c3d.org sample folder): sample 01 and 08 are the EB015 gait trial (26 points, 50 Hz,
frames 1-450) in six storage variants and four layouts, sample 02 a Vicon 370 trial
(36 points, 50 Hz, frames 1-89) stored six ways.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinematics.capture import Capture
from kinematics.errors import KinematicsInputError
from kinematics.io import read_untrusted
from kinematics.io.c3d import read_c3d

DATA = Path(__file__).resolve().parents[2] / "data"
ORG = DATA / "c3d_org"
CORPUS = sorted([*ORG.glob("*.c3d"), *(DATA / "c3d").glob("*.c3d")])

#: file: (points, rate in Hz, first frame, frames), as documented by the sample
DOCUMENTED = {
    "sample01_Eb015pi.c3d": (26, 50.0, 1, 450),
    "sample01_Eb015si.c3d": (26, 50.0, 1, 450),
    "sample08_TESTBPI.c3d": (26, 50.0, 1, 450),
    **{
        f"sample02_{v}_{k}.c3d": (36, 50.0, 1, 89)
        for v in ("pc", "dec", "sgi")
        for k in ("int", "real")
    },
}

#: files refused, and what the refusal says is wrong
REFUSED = {
    "sample06_MACsample.c3d": "ANALOG:OFFSET gives no values",
    "sample18_bad_parameter_section.c3d": "ANALOG:OFFSET gives no values",
}
#: files both readers read
BOTH = [
    ORG / "sample01_Eb015pi.c3d",
    ORG / "sample08_TESTBPI.c3d",
    *(ORG / f"sample02_{v}_{k}.c3d" for v in ("pc", "dec") for k in ("int", "real")),
    DATA / "c3d" / "pyCGM_Movement_trial.c3d",
    DATA / "c3d" / "ktk_kinematics_tennis_serve.c3d",
]


def points(capture: Capture) -> np.ndarray:
    """(n_frames, n_points, 3), markers then model outputs."""
    return np.stack([ch.values for ch in (*capture.markers, *capture.model_outputs)], axis=1)


def test_every_sample_is_read_or_refused_in_one_clean_line() -> None:
    read, refused = [], []
    for path in CORPUS:
        try:
            read_untrusted(path, name=path.name)
            read.append(path.name)
        except KinematicsInputError as exc:
            message = str(exc)
            assert "\n" not in message and message.startswith(f"{path.name}: not a readable C3D")
            assert message.endswith("re-export the trial as C3D from the capture software")
            assert REFUSED.get(path.name, "(not expected)") in message
            refused.append(path.name)
    assert sorted(refused) == sorted(REFUSED)
    assert len(read) == len(CORPUS) - len(REFUSED)


@pytest.mark.parametrize("name", sorted(DOCUMENTED))
def test_a_sample_has_the_points_rate_and_frames_its_documentation_gives(name: str) -> None:
    capture = read_c3d(ORG / name)
    n_points, rate, first, n_frames = DOCUMENTED[name]
    assert len(capture.markers) + len(capture.model_outputs) == n_points
    assert (capture.rate_hz, capture.first_frame, capture.n_frames) == (rate, first, n_frames)
    assert capture.units == "mm"


@pytest.mark.parametrize("kind", ["int", "real"])
def test_intel_dec_and_sgi_storage_give_the_same_trial(kind: str) -> None:
    pc, dec, sgi = (read_c3d(ORG / f"sample02_{v}_{kind}.c3d") for v in ("pc", "dec", "sgi"))
    assert [ch.label for ch in pc.markers] == [ch.label for ch in dec.markers]
    assert [ch.label for ch in pc.markers] == [ch.label for ch in sgi.markers]
    for other in (dec, sgi):
        np.testing.assert_array_equal(np.isnan(points(other)), np.isnan(points(pc)))
    np.testing.assert_allclose(points(sgi), points(pc), rtol=1e-6, atol=1e-4)
    # the DEC integer file differs from the others by one step (POINT:SCALE, 0.28 mm) in
    # 59 of its 9612 coordinates, in its bytes: a rounding of the program that wrote it
    step = 0.2812 if kind == "int" else 1e-4
    np.testing.assert_allclose(points(dec), points(pc), rtol=1e-6, atol=step)


def test_integer_and_float_storage_agree_within_the_integer_scale() -> None:
    ints, reals = read_c3d(ORG / "sample02_pc_int.c3d"), read_c3d(ORG / "sample02_pc_real.c3d")
    np.testing.assert_array_equal(np.isnan(points(ints)), np.isnan(points(reals)))
    assert np.nanmax(np.abs(points(ints) - points(reals))) <= 0.2812  # one POINT:SCALE step


@pytest.mark.parametrize("path", BOTH, ids=[p.name for p in BOTH])
def test_ezc3d_and_the_c3d_package_give_the_same_capture(path: Path) -> None:
    a, b = read_c3d(path, reader="ezc3d"), read_c3d(path, reader="c3d")
    assert (a.rate_hz, a.units, a.first_frame, a.n_frames) == (
        b.rate_hz,
        b.units,
        b.first_frame,
        b.n_frames,
    )
    assert [ch.label for ch in a.markers] == [ch.label for ch in b.markers]
    assert [(ch.label, ch.units) for ch in a.model_outputs] == [
        (ch.label, ch.units) for ch in b.model_outputs
    ]
    np.testing.assert_array_equal(np.isnan(points(a)), np.isnan(points(b)))
    np.testing.assert_allclose(points(a), points(b), rtol=1e-6, atol=1e-4)  # float32 inside


def test_a_file_ezc3d_declines_for_its_parameter_types_is_read_with_the_c3d_package() -> None:
    path = ORG / "sample13_golfswing.c3d"  # Phoenix: ANALOG:OFFSET stored as floats
    with pytest.raises(KinematicsInputError) as refused:
        read_c3d(path, reader="ezc3d")
    assert "INT" not in str(refused.value)  # said in the library's words, not ezc3d's
    capture = read_c3d(path)
    assert capture.n_frames > 0 and len(capture.markers) > 0
    assert not np.isnan(points(capture)).all()


def test_a_file_written_on_an_sgi_machine_is_read_like_its_intel_twin() -> None:
    sgi, pc = read_c3d(ORG / "sample01_Eb015si.c3d"), read_c3d(ORG / "sample01_Eb015pi.c3d")
    np.testing.assert_allclose(points(sgi), points(pc), rtol=1e-6, atol=1e-4)


def test_points_whose_residuals_are_all_negative_are_all_missing() -> None:
    # the sample's documentation: every residual is -1, so no point is valid
    capture = read_c3d(ORG / "sample16_basketball.c3d")
    assert capture.n_frames > 0 and np.isnan(points(capture)).all()
