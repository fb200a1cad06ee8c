"""The angle dictionary as the pages need it: groups, labels, units, signs.

Everything is read from :mod:`kinematics.angles`; nothing is restated here except how a
name is turned into words and what a group heading says.
"""

from __future__ import annotations

from functools import cache

from kinematics import angles

#: The dictionary states degrees once, for every angle (see :mod:`kinematics`).
DEFAULT_UNIT = "deg"

_GROUP_TITLES = {"palm": "Palm arch", "arm": "Arm (Vicon Upper Limb model)", "wrist": "UJI wrist"}


def label(a: angles.Angle) -> str:
    """``MCP2 flexion``, ``CMC1 abduction``; arm angles by their name (``elbow flexion``)."""
    return a.label


def unit(a: angles.Angle) -> str:
    return getattr(a, "unit", DEFAULT_UNIT)


@cache
def groups() -> tuple[dict, ...]:
    """One JSON-ready record per group of :data:`kinematics.angles.GROUPS`, in that order."""
    out = []
    for key in angles.GROUPS:
        members = [a for a in angles.ALL_ANGLES if a.group == key]
        joints = list(dict.fromkeys(a.joint for a in members))
        title = _GROUP_TITLES.get(key, key.capitalize())
        if key not in ("arm", "wrist"):
            title = f"{title} · {', '.join(joints)}"
        out.append(
            {
                "key": key,
                "title": title,
                "unit": unit(members[0]) if members else DEFAULT_UNIT,
                "angles": [
                    {
                        "name": a.name,
                        "label": label(a),
                        "joint": a.joint,
                        "kind": a.kind,
                        "sign": a.sign,
                        "reference": a.reference,
                        "unit": unit(a),
                    }
                    for a in members
                ],
            }
        )
    return tuple(out)


def by_name() -> dict[str, dict]:
    return {a["name"]: {**a, "group": g["key"]} for g in groups() for a in g["angles"]}


def default_angle() -> str:
    """The angle a single-angle plot starts on: the first flexion of the index finger."""
    index = next(g for g in groups() if g["key"] == "index")
    return next(a["name"] for a in index["angles"] if a["kind"] == "flexion")
