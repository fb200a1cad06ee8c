import numpy as np
import pytest

from kinematics.capture import Capture, Channel
from kinematics.errors import KinematicsInputError
from kinematics.markers import (
    FINGER_MARKERS,
    HAND_MARKERS,
    OPTIONAL,
    REQUIRED,
    THUMB,
    WRIST,
    MarkerMap,
    builtin_profiles,
    detect_side,
    display_name,
    load_profile,
    map_markers,
    require_markers,
)

N = 4


def values_for(i: int) -> np.ndarray:
    """Distinct, known positions for the i-th label: (N, 3)."""
    return np.arange(N * 3, dtype=np.float64).reshape(N, 3) + 100.0 * i


def make_capture(labels: list[str], source: str = "ref1.csv") -> Capture:
    channels = []
    for i, label in enumerate(labels):
        subject, _, name = label.partition(":") if ":" in label else ("", "", label)
        channels.append(Channel(label, name, subject, "mm", values_for(i)))
    return Capture(source, "vicon-csv", 100.0, np.arange(10, 10 + N), "mm", tuple(channels))


def right_hand(prefix: str = "", skip: tuple[str, ...] = ()) -> list[str]:
    return [prefix + display_name(m, "right") for m in HAND_MARKERS if m not in skip]


# --- the marker set ---------------------------------------------------------------------


def test_the_marker_set_has_29_markers_and_27_required():
    assert len(HAND_MARKERS) == 29 == len(set(HAND_MARKERS))
    assert THUMB == ("CMC1", "MCP1A", "MCP1B", "IP1", "FT1")
    assert FINGER_MARKERS[4] == ("CMC4", "MCP4", "PIP4", "DIP4", "FT4")
    assert WRIST == ("WRC", "WRA", "WRB", "FRA")
    assert set(REQUIRED) == set(HAND_MARKERS) - {"CMC3", "CMC4"}
    assert len(REQUIRED) == 27 and OPTIONAL == ("CMC3", "CMC4")


def test_display_name_puts_the_side_on_wrist_markers_only():
    assert display_name("WRC", "right") == "RWRC"
    assert display_name("FRA", "left") == "LFRA"
    assert display_name("CMC2", "left") == "CMC2"
    with pytest.raises(KinematicsInputError, match="right, left"):
        display_name("WRC", "both")


# --- label matching ---------------------------------------------------------------------


def test_it_drops_a_subject_prefix_with_spaces_and_digits_and_ignores_case():
    cap = make_capture(["Daphnee Smith 2:cmc2", "Daphnee Smith 2:Ft1 ", "Daphnee Smith 2:rwra"])
    mm = map_markers(cap, side="right")
    assert mm.subject == "Daphnee Smith 2"
    assert list(mm.points) == ["FT1", "CMC2", "WRA"]
    assert mm.labels["CMC2"] == "Daphnee Smith 2:cmc2"
    np.testing.assert_array_equal(mm.points["FT1"], values_for(1))
    np.testing.assert_array_equal(mm.points["WRA"], values_for(2))


def test_it_accepts_the_session_side_prefix_on_hand_markers():
    right = map_markers(make_capture(["RCMC2", "LCMC5", "RWRA"]), side="right")
    assert set(right.points) == {"CMC2", "WRA"}
    assert right.unmatched == ("LCMC5",)
    left = map_markers(make_capture(["RCMC2", "LCMC5", "LWRA"]), side="left")
    assert set(left.points) == {"CMC5", "WRA"}
    assert left.unmatched == ("RCMC2",)


def test_it_maps_the_wrist_markers_of_the_session_side_only():
    mm = map_markers(make_capture(["S:RWRC", "S:LWRC", "S:RFRA", "S:WRB"]), side="right")
    assert mm.labels == {"WRC": "S:RWRC", "WRB": "S:WRB", "FRA": "S:RFRA"}
    assert mm.unmatched == ("S:LWRC",)


def test_it_maps_rfin_to_mcp3():
    mm = map_markers(make_capture(["S:RFIN", "S:RWRA"]), side="right")
    assert mm.labels["MCP3"] == "S:RFIN"
    np.testing.assert_array_equal(mm.points["MCP3"], values_for(0))


def test_it_maps_lfin_to_mcp3_in_a_left_session_only():
    assert "MCP3" in map_markers(make_capture(["LFIN", "LWRA"]), side="left").points
    assert "MCP3" not in map_markers(make_capture(["LFIN", "RWRA"]), side="right").points


def test_it_prefers_a_measured_mcp3_over_rfin():
    mm = map_markers(make_capture(["S:RFIN", "S:MCP3"]), side="right")
    assert mm.labels["MCP3"] == "S:MCP3"
    np.testing.assert_array_equal(mm.points["MCP3"], values_for(1))
    assert mm.unmatched == ("S:RFIN",)


def test_its_points_are_read_only_views_of_the_capture_arrays():
    cap = make_capture(["CMC2", "RWRA"])
    mm = map_markers(cap, side="right")
    with pytest.raises(ValueError, match="read-only"):
        mm.points["CMC2"][:] = -1.0
    np.testing.assert_array_equal(cap.markers[0].values, values_for(0))
    assert cap.markers[0].values.flags.writeable


def test_it_picks_the_subject_with_the_most_hand_markers():
    labels = ["boite:CMC1", "boite:coin1", "boite:coin2"] + right_hand("Daphnee:")
    mm = map_markers(make_capture(labels))
    assert mm.subject == "Daphnee"
    assert set(mm.points) == set(HAND_MARKERS)
    assert mm.unmatched == ()
    assert mm.labels["CMC1"] == "Daphnee:CMC1"
    np.testing.assert_array_equal(mm.points["CMC1"], values_for(3))


def test_it_refuses_two_labels_for_one_marker_naming_both():
    cap = make_capture(["S:CMC2", "S:RCMC2", "S:RWRA"])
    with pytest.raises(KinematicsInputError) as err:
        map_markers(cap, side="right")
    assert "ref1.csv" in str(err.value)
    assert "'S:CMC2'" in str(err.value) and "'S:RCMC2'" in str(err.value)


def test_it_refuses_two_subjects_with_as_many_hand_markers():
    cap = make_capture(["A:CMC2", "A:RWRA", "B:CMC2", "B:RWRA"])
    with pytest.raises(KinematicsInputError, match="'A' and 'B'"):
        map_markers(cap, side="right")


def test_it_refuses_a_marker_whose_values_are_not_n_by_3():
    bad = Channel("CMC2", "CMC2", "", "mm", np.zeros((N, 2)))
    cap = Capture("t.csv", "trc", 100.0, np.arange(N), "mm", (bad,))
    with pytest.raises(KinematicsInputError, match=r"t\.csv.*'CMC2'.*\(4, 3\)"):
        map_markers(cap, side="right")


def test_it_refuses_an_unknown_side():
    with pytest.raises(KinematicsInputError, match="auto, right, left; found 'up'"):
        map_markers(make_capture(["CMC2"]), side="up")


# --- profiles ---------------------------------------------------------------------------


def test_the_default_profile_is_uji_the_canonical_names():
    uji = load_profile(None)
    assert uji.name == "uji"
    assert uji.aliases == {m: m for m in HAND_MARKERS}
    assert {"uji", "vicon-hand-long"} <= set(builtin_profiles())


def test_the_vicon_hand_long_profile_maps_long_labels():
    labels = ["P:RINDEX_MCP", "P:thumb_tip", "P:LITTLE_TIP", "P:RWRIST_RADIAL", "P:RWRB"]
    mm = map_markers(make_capture(labels), profile="vicon-hand-long")
    assert mm.side == "right" and mm.profile == "vicon-hand-long"
    assert mm.labels == {
        "FT1": "P:thumb_tip",
        "MCP2": "P:RINDEX_MCP",
        "FT5": "P:LITTLE_TIP",
        "WRA": "P:RWRIST_RADIAL",
        "WRB": "P:RWRB",
    }


def test_a_profile_alias_is_matched_after_the_side_letter_is_dropped():
    prof = load_profile("vicon-hand-long")
    mm = map_markers(make_capture(["LRING_PIP", "RING_DIP", "LWRA"]), side="left", profile=prof)
    assert mm.labels == {"PIP4": "LRING_PIP", "DIP4": "RING_DIP", "WRA": "LWRA"}


def test_it_loads_a_profile_from_a_json_file(tmp_path):
    path = tmp_path / "lab.json"
    path.write_text('{"name": "lab", "aliases": {"Pouce_Bout": "ft1", "idx_base": "CMC2"}}')
    prof = load_profile(str(path))
    assert prof.name == "lab"
    assert prof.aliases == {"POUCE_BOUT": "FT1", "IDX_BASE": "CMC2"}
    mm = map_markers(make_capture(["s:pouce_bout", "s:RIDX_BASE"]), side="right", profile=prof)
    assert mm.labels == {"FT1": "s:pouce_bout", "CMC2": "s:RIDX_BASE"}


def test_it_loads_a_profile_from_a_toml_file(tmp_path):
    path = tmp_path / "lab2.toml"
    path.write_text('description = "x"\n[aliases]\nTHUMBTIP = "FT1"\n')
    prof = load_profile(str(path))
    assert prof.name == "lab2"
    assert prof.aliases == {"THUMBTIP": "FT1"}


def test_it_refuses_an_unknown_profile_name():
    with pytest.raises(KinematicsInputError) as err:
        load_profile("nonesuch")
    assert "'nonesuch'" in str(err.value) and "uji" in str(err.value)


def test_it_refuses_a_missing_profile_file(tmp_path):
    with pytest.raises(KinematicsInputError, match="gone.json.*file not found"):
        load_profile(str(tmp_path / "gone.json"))


def test_it_refuses_a_profile_file_that_is_not_json(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"aliases": {"A": "FT1",}\n')
    with pytest.raises(KinematicsInputError, match="'broken.json'.*not valid JSON at line 1"):
        load_profile(str(path))


def test_it_refuses_a_profile_alias_to_a_non_canonical_name(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"aliases": {"TIP": "FT6"}}')
    with pytest.raises(KinematicsInputError, match="'bad.json'.*'TIP' maps to 'FT6'.*CMC1"):
        load_profile(str(path))


def test_it_refuses_a_profile_without_aliases(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text('name = "x"\n')
    with pytest.raises(KinematicsInputError, match="'empty.toml': no 'aliases' table"):
        load_profile(str(path))


# --- side detection ---------------------------------------------------------------------


def test_it_detects_a_right_hand_from_the_wrist_markers():
    assert detect_side(make_capture(right_hand("S:"))) == "right"


def test_it_detects_a_left_hand_from_the_wrist_markers():
    assert detect_side(make_capture(["s:lwra", "s:LWRB", "s:CMC2", "s:RING_MCP"])) == "left"


def test_map_markers_uses_the_detected_side():
    mm = map_markers(make_capture(["LCMC2", "LWRC"]))
    assert mm.side == "left" and set(mm.points) == {"CMC2", "WRC"}


def test_it_refuses_wrist_markers_of_both_sides():
    with pytest.raises(KinematicsInputError) as err:
        detect_side(make_capture(["S:RWRA", "S:LWRB"], source="task.csv"))
    message = str(err.value)
    assert message.startswith("task.csv:")
    assert "S:RWRA" in message and "S:LWRB" in message


def test_it_refuses_a_capture_without_wrist_markers():
    with pytest.raises(KinematicsInputError) as err:
        detect_side(make_capture(["S:CMC2", "S:FT1"], source="task.csv"))
    message = str(err.value)
    assert message.startswith("task.csv:")
    assert "RWRC/RWRA/RWRB/RFRA" in message and "S:CMC2, S:FT1" in message


# --- required markers -------------------------------------------------------------------


def test_it_accepts_a_capture_with_every_required_marker():
    mm = map_markers(make_capture(right_hand(skip=OPTIONAL)), side="right")
    require_markers(mm, REQUIRED, source="ref1.csv", role="Ref1")


def test_a_missing_marker_message_names_file_role_marker_and_a_close_label():
    labels = right_hand("Daphnee:", skip=("CMC2", "CMC3", "CMC4")) + ["Daphnee:CMC_2"]
    mm = map_markers(make_capture(labels), side="right")
    with pytest.raises(KinematicsInputError) as err:
        require_markers(mm, REQUIRED, source="ref1.csv", role="Ref1")
    message = str(err.value)
    assert message.startswith("ref1.csv: Ref1 marker CMC2 is missing")
    assert "expected the 27 required hand markers: CMC1, MCP1A" in message
    assert "found 26 of them" in message
    assert "Daphnee:CMC_2" in message


def test_a_missing_wrist_marker_is_named_with_its_side():
    mm = map_markers(make_capture(right_hand(skip=("WRC", "FRA"))), side="right")
    with pytest.raises(KinematicsInputError, match=r"task\.csv: task markers RWRC, RFRA are"):
        require_markers(mm, REQUIRED, source="task.csv", role="task")


def test_a_marker_map_is_frozen():
    mm = MarkerMap("right", "", {}, {}, ())
    with pytest.raises(AttributeError):
        mm.side = "left"  # type: ignore[misc]
