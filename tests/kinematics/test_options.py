"""The processing options: one definition, one set of messages."""

from __future__ import annotations

import dataclasses

import pytest

from kinematics import cli
from kinematics.errors import KinematicsInputError
from kinematics.options import OPTIONS, ProcessOptions, problems
from kinematics.pipeline import check_session, process_session


def test_every_option_is_a_field_of_process_options_and_only_the_arm_mapping_is_not_offered():
    fields = [f.name for f in dataclasses.fields(ProcessOptions)]
    assert [o.name for o in OPTIONS] == [n for n in fields if n != "arm_mapping"]
    for option in OPTIONS:
        assert option.default == getattr(ProcessOptions(), option.name)
        if option.kind == "choice":
            assert option.default in option.values


def test_default_options_have_no_problems():
    assert problems(ProcessOptions()) == []


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        ({"side": "both"}, "The side must be one of auto, right, left; got 'both'."),
        (
            {"cmc34": "guess"},
            "The CMC3/CMC4 mode must be one of auto, measured, interpolate; got 'guess'.",
        ),
        ({"max_gap": -1}, "The gap limit must be a whole number of frames, 0 or more; got -1."),
        ({"max_gap": 2.5}, "The gap limit must be a whole number of frames, 0 or more; got 2.5."),
        ({"lowpass_hz": 0.0}, "The low-pass cut-off must be above 0 Hz; got 0.0."),
        ({"lowpass_hz": float("nan")}, "The low-pass cut-off must be above 0 Hz; got nan."),
    ],
)
def test_each_bad_option_is_named_with_what_was_expected(changes, expected):
    assert problems(dataclasses.replace(ProcessOptions(), **changes)) == [expected]


def test_a_profile_file_is_refused_only_where_files_are_not_allowed():
    options = ProcessOptions(profile="profiles/lab.toml")
    assert problems(options) == []
    assert problems(options, profile_files=False) == [
        "Choose a built-in marker-set profile by name."
    ]


def test_every_problem_is_reported_at_once():
    found = problems(ProcessOptions(side="x", cmc34="y", max_gap=-2, lowpass_hz=-1.0))
    assert len(found) == 4


def test_from_values_ignores_unknown_names_and_reads_a_blank_profile_as_the_default():
    options = ProcessOptions.from_values({"max_gap": 3, "profile": "", "retired_option": 1})
    assert options == ProcessOptions(max_gap=3, profile=None)
    assert ProcessOptions.from_values(options.values()) == options


def test_the_library_refuses_bad_options_with_the_same_words(tmp_path):
    bad = ProcessOptions(side="both")
    [problem] = check_session(None, None, [], bad)  # type: ignore[arg-type]
    assert (problem.source, problem.message) == ("options", problems(bad)[0])
    with pytest.raises(KinematicsInputError, match="The side must be one of"):
        process_session(None, None, [], bad)  # type: ignore[arg-type]


def test_the_command_line_refuses_a_bad_option_with_the_same_words(tmp_path, capsys):
    status = cli.main(
        ["process", "--ref1", "a", "--ref2", "b", "--task", "c", "--out", str(tmp_path)]
        + ["--lowpass", "-2"]
    )
    assert status == cli.EXIT_BAD_INPUT
    assert capsys.readouterr().err == (
        "error: The low-pass cut-off must be above 0 Hz; got -2.0.\n"
    )


def test_the_command_line_offers_every_option_with_its_default():
    args = cli.build_parser().parse_args(
        ["process", "--ref1", "a", "--ref2", "b", "--task", "c", "--out", "o"]
    )
    assert {o.name: getattr(args, o.name) for o in OPTIONS} == ProcessOptions().values()
