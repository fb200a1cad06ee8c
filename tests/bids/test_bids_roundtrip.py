"""write_bids then read_bids gives back the dataset, participants and recordings."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from pathlib import Path

import bids_cases
import numpy as np
import pytest

from kinematics.angles import BY_NAME
from kinematics.bids import Recording, read_bids, write_bids
from kinematics.errors import KinematicsInputError
from kinematics.options import ProcessOptions
from kinematics.precision import ANGLE_DECIMALS, round_values

CASES = bids_cases.MAPPED + bids_cases.PLAIN[1:]


@pytest.fixture(scope="module")
def written() -> list[Recording]:
    return [bids_cases.recording(c) for c in CASES]


def _write(root: Path, recordings: list[Recording]) -> list[Path]:
    return write_bids(root, bids_cases.INFO, bids_cases.participants(CASES), iter(recordings))


def _digests(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_reading_back_gives_the_dataset_and_the_participants(tmp_path, written):
    _write(tmp_path / "bids", written)
    info, participants, _ = read_bids(tmp_path / "bids")
    assert info == bids_cases.INFO
    assert participants == sorted(
        bids_cases.participants(CASES), key=lambda p: _label_of(tmp_path / "bids", p.code)
    )


def _label_of(root: Path, code: str) -> str:
    rows = (root / "participants.tsv").read_text(encoding="utf-8").splitlines()[1:]
    return next(r.split("\t")[0] for r in rows if r.split("\t")[1] == code)


def test_reading_back_gives_every_recording_at_the_written_precision(tmp_path, written):
    _write(tmp_path / "bids", written)
    _, _, read = read_bids(tmp_path / "bids")
    key = lambda r: (r.subject, r.session, r.task, r.run)  # noqa: E731
    assert sorted(map(key, read)) == sorted(map(key, written))
    by_key = {key(r): r for r in read}
    for rec in written:
        back = by_key[key(rec)]
        assert back.marker_names == rec.marker_names
        np.testing.assert_array_equal(back.positions, round_values(rec.positions, 4))
        assert back.angle_names == rec.angle_names
        np.testing.assert_array_equal(back.angles, round_values(rec.angles, ANGLE_DECIMALS))
        np.testing.assert_array_equal(back.filled, rec.filled)
        np.testing.assert_array_equal(back.quality_flags, rec.quality_flags)
        assert sorted(back.events, key=lambda e: e.frame) == sorted(
            rec.events, key=lambda e: e.frame
        )
        same = ("side", "cmc34", "sampling_hz", "tracking_system", "manufacturer")
        assert [getattr(back, f) for f in same] == [getattr(rec, f) for f in same]
        assert (back.first_frame, back.label, back.role) == (rec.first_frame, rec.label, "task")
        trial = ("grasp_type", "repetition", "session_date", "protocol", "options")
        assert [getattr(back, f) for f in trial] == [getattr(rec, f) for f in trial]
        # a tab cannot be written in a TSV cell: it comes back as a space
        assert back.object_name == rec.object_name.replace("\t", " ")
        # each channel says what a positive value means, in the dictionary's words
        signs = [BY_NAME[a].sign for a in back.angle_names]
        assert all(s in d for s, d in zip(signs, back.angle_descriptions, strict=True))


def test_gap_filled_samples_are_marked_in_the_derived_angles(tmp_path, written):
    rec = written[0]  # PIP3 missing in frames 20-25, filled
    assert rec.filled[20:26].any() and not rec.filled[:20].any()
    _write(tmp_path / "bids", [rec])
    back = read_bids(tmp_path / "bids")[2][0]
    np.testing.assert_array_equal(back.filled, rec.filled)
    assert np.isnan(back.positions[20:26, rec.marker_names.index("PIP3")]).all()


def test_missing_samples_come_back_missing(tmp_path, written):
    rec = written[0]
    positions = rec.positions.copy()
    positions[5:9, 2] = np.nan
    angles = rec.angles.copy()
    angles[3, :4] = np.nan
    holed = Recording(**{**rec.__dict__, "positions": positions, "angles": angles})
    _write(tmp_path / "bids", [holed])
    back = read_bids(tmp_path / "bids")[2][0]
    assert np.isnan(back.positions[5:9, 2]).all()
    assert np.isnan(back.angles[3, :4]).all()
    assert np.isfinite(back.positions[:5]).all()


def test_two_builds_of_the_same_input_are_byte_identical(tmp_path, written):
    first = _write(tmp_path / "a", written)
    second = _write(tmp_path / "b", [bids_cases.recording(c) for c in CASES])
    assert [p.relative_to(tmp_path / "a") for p in first] == [
        p.relative_to(tmp_path / "b") for p in second
    ]
    assert _digests(tmp_path / "a") == _digests(tmp_path / "b")


def test_recordings_are_written_one_at_a_time(tmp_path, written):
    root = tmp_path / "bids"
    seen: list[int] = []

    def stream() -> Iterator[Recording]:
        for rec in written:
            # when the next recording is asked for, the previous one is on disk
            seen.append(len(list(root.rglob("*_motion.tsv"))))
            yield rec

    write_bids(root, bids_cases.INFO, bids_cases.participants(CASES), stream())
    assert seen == [2 * i for i in range(len(written))]  # raw + derived per recording


def test_it_refuses_a_folder_that_is_not_empty(tmp_path, written):
    (tmp_path / "bids").mkdir()
    (tmp_path / "bids" / "old.txt").write_text("x")
    with pytest.raises(KinematicsInputError, match="expected an empty folder"):
        _write(tmp_path / "bids", written[:1])


def test_it_refuses_a_recording_of_an_unknown_subject(tmp_path, written):
    stranger = Recording(**{**written[0].__dict__, "subject": "nobody"})
    with pytest.raises(KinematicsInputError, match="'nobody' is not among the participants"):
        _write(tmp_path / "bids", [stranger])


def test_it_refuses_two_recordings_with_the_same_file_name(tmp_path, written):
    with pytest.raises(KinematicsInputError, match="expected different run numbers"):
        _write(tmp_path / "bids", [written[0], written[0]])


def test_it_refuses_positions_of_the_wrong_shape(tmp_path, written):
    bad = Recording(**{**written[0].__dict__, "positions": written[0].positions[:, :3]})
    with pytest.raises(KinematicsInputError, match=r"positions has shape .*expected"):
        _write(tmp_path / "bids", [bad])


def test_it_refuses_a_session_code_with_a_tab(tmp_path, written):
    bad = Recording(**{**written[0].__dict__, "session": "day\t1"})
    with pytest.raises(KinematicsInputError, match="session code 'day\\\\t1': expected"):
        _write(tmp_path / "bids", [bad])


def test_it_refuses_events_of_one_run_from_two_tracking_systems(tmp_path, written):
    rec = written[0]
    assert rec.events
    other = Recording(**{**rec.__dict__, "tracking_system": "optitrack"})
    with pytest.raises(KinematicsInputError, match="another tracking system of this run"):
        _write(tmp_path / "bids", [rec, other])


def test_a_participant_without_recordings_is_left_out(tmp_path, written):
    _write(tmp_path / "bids", [r for r in written if r.subject == "P02"])
    _, participants, _ = read_bids(tmp_path / "bids")
    assert [p.code for p in participants] == ["P02"]


def test_the_processing_options_word_for_interpolated_cmc34_is_taken(tmp_path, written):
    rec = Recording(**{**written[0].__dict__, "cmc34": "interpolate"})
    _write(tmp_path / "bids", [rec])
    assert read_bids(tmp_path / "bids")[2][0].cmc34 == "interpolated"


def test_the_trial_and_session_metadata_are_in_the_scans_and_sessions_tables(tmp_path, written):
    _write(tmp_path / "bids", written)
    rows = [
        line.split("\t")
        for path in sorted((tmp_path / "bids").glob("sub-P02/ses-*/*_scans.tsv"))
        for line in path.read_text(encoding="utf-8").splitlines()
    ]
    assert rows[0][-3:] == ["grasp_type", "object", "repetition"]
    assert [r[-3:] for r in rows[1:]] == [["33", "n/a", "1"], ["33", "n/a", "2"]]
    sessions = (tmp_path / "bids" / "sub-P02" / "sub-P02_sessions.tsv").read_text()
    assert sessions.splitlines() == [
        "session_id\tsession_code\tdate\tprotocol",
        "ses-s1\ts1\t2026-03-04\tn/a",
    ]
    derived = next((tmp_path / "bids" / "derivatives").glob("ujihand/sub-P02/ses-s1/*_scans.tsv"))
    assert derived.read_text().splitlines()[:2] == [
        "filename\tside\tcmc34\tmax_gap\tlowpass_hz\tprofile",
        "motion/sub-P02_ses-s1_task-graspballx12ba85b7_tracksys-vicon_run-1_motion.tsv"
        "\tauto\tauto\t10\t6.0\tn/a",
    ]


def test_a_reference_reads_back_without_processing_options(tmp_path):
    cases = bids_cases.MAPPED[:1]
    root = tmp_path / "bids"
    write_bids(
        root,
        bids_cases.INFO,
        bids_cases.participants(cases),
        bids_cases.recordings(cases, references=True),
    )
    by_role = {r.role: r for r in read_bids(root)[2]}
    assert by_role["ref1"].options is None and by_role["task"].options is not None
    assert by_role["ref1"].session_date == by_role["task"].session_date == "2026-03-02"
    assert by_role["ref1"].grasp_type is None and by_role["task"].grasp_type == 1


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"grasp_type": 34}, "grasp type 34, expected a Feix number 1 to 33"),
        ({"repetition": 0}, "repetition 0, expected 1 or more"),
        ({"session_date": "2.3.2026"}, "date '2.3.2026', expected YYYY-MM-DD"),
        ({"options": ProcessOptions(max_gap=-1)}, "max_gap .* must be a whole number"),
    ],
)
def test_it_refuses_trial_values_it_cannot_write(tmp_path, written, change, message):
    bad = Recording(**{**written[0].__dict__, **change})
    with pytest.raises(KinematicsInputError, match=message):
        _write(tmp_path / "bids", [bad])


def test_it_refuses_two_dates_for_one_session(tmp_path, written):
    run2 = Recording(**{**written[2].__dict__, "session_date": "2026-03-05"})
    with pytest.raises(KinematicsInputError, match="expected those of the session's other"):
        _write(tmp_path / "bids", [written[1], run2])


def test_a_tree_another_program_wrote_is_refused_naming_its_description(tmp_path, written):
    _write(tmp_path / "bids", written[:1])
    description = tmp_path / "bids" / "dataset_description.json"
    content = json.loads(description.read_text())
    content["GeneratedBy"] = [{"Name": "fMRIPrep"}]
    description.write_text(json.dumps(content))
    with pytest.raises(
        KinematicsInputError, match=r"GeneratedBy names \['fMRIPrep'\], expected 'ujihand'"
    ):
        read_bids(tmp_path / "bids")


def test_a_bad_option_in_the_derived_scans_is_refused_naming_the_line(tmp_path, written):
    _write(tmp_path / "bids", written[1:2])
    derived = next((tmp_path / "bids" / "derivatives").rglob("*_scans.tsv"))
    derived.write_text(derived.read_text().replace("\t10\t6.0\t", "\tten\t6.0\t"))
    with pytest.raises(
        KinematicsInputError, match=r"_scans.tsv line 2 \(derivatives\): max_gap 'ten'"
    ):
        read_bids(tmp_path / "bids")
