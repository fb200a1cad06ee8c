"""The angle dictionary and the caller's consortia through the API."""

from __future__ import annotations

import pytest

from kinematics import angles
from tests.web.api.conftest import client_for
from ujiweb.labs.models import Consortium, Role

pytestmark = pytest.mark.django_db


def test_the_angle_dictionary_lists_every_angle_with_its_conventions(api):
    rows = api.get("/api/v1/angles/").json()
    assert [r["name"] for r in rows] == [a.name for a in angles.ALL_ANGLES]
    mcp2 = next(r for r in rows if r["name"] == "mcp2_flexion")
    assert mcp2 == {
        "name": "mcp2_flexion",
        "label": "MCP2 flexion",
        "group": "index",
        "joint": "MCP2",
        "axis": "Z",
        "units": "deg",
        "positive": angles.BY_NAME["mcp2_flexion"].sign,
        "reference": "Ref1",
        "uji25": True,
        "opensim_coordinate": "mcp2_flexion",
    }
    by_name = {r["name"]: r for r in rows}
    assert by_name["cmc1_flexion"]["reference"] == "Ref2"
    assert by_name["elbow_flexion"]["reference"] == "none"
    assert by_name["mcp2_rotation"]["opensim_coordinate"] is None
    assert by_name["mcp2_rotation"]["uji25"] is False


def test_the_model_has_twenty_five_anatomical_angles(api):
    rows = api.get("/api/v1/angles/", {"uji25": "true"}).json()
    assert len(rows) == 25
    assert {"uji_wrist_flexion", "uji_wrist_deviation", "cmc4_flexion"} <= {r["name"] for r in rows}
    assert all(r["reference"] in ("Ref1", "Ref2") for r in rows)


def test_the_angle_dictionary_filters_by_group(api):
    rows = api.get("/api/v1/angles/", {"group": "thumb"}).json()
    assert rows and {r["group"] for r in rows} == {"thumb"}
    assert api.get("/api/v1/angles/", {"group": "toes"}).status_code == 400


def test_consortia_are_those_of_the_callers_labs_with_their_labs(make_user, make_lab):
    alice, bob, carol = make_user("a1"), make_user("b1"), make_user("c1")
    lab_a = make_lab("Lab A", {alice: Role.VIEWER})
    lab_b = make_lab("Lab B", {bob: Role.MANAGER})
    make_lab("Lab C", {carol: Role.MANAGER})
    hands = Consortium.objects.create(name="Hands", slug="hands")
    hands.labs.set([lab_a, lab_b])
    Consortium.objects.create(name="Feet", slug="feet")
    for user in (alice, bob):
        body = client_for(user).get("/api/v1/consortia/").json()
        assert [c["name"] for c in body["results"]] == ["Hands"]
        assert body["results"][0]["id"] == str(hands.public_id)
        assert sorted(x["name"] for x in body["results"][0]["labs"]) == ["Lab A", "Lab B"]
    assert client_for(carol).get("/api/v1/consortia/").json()["results"] == []
