"""The angle dictionary as the API publishes it (``GET /api/v1/angles/``).

Every field is read from :mod:`kinematics.angles`; the exports name their angles by the
``name`` of these records and point to the dictionary's address.
"""

from __future__ import annotations

from functools import cache

from kinematics import angles

#: Where the exports say the angle dictionary is.
ANGLES_URL = "/api/v1/angles/"
#: Every angle is in degrees (see :mod:`kinematics`).
UNITS = "deg"


def _reference(a: angles.Angle) -> str:
    """Ref1, Ref2, or "none" for the arm angles (Vicon's model has no reference posture)."""
    return a.reference if a.reference in ("Ref1", "Ref2") else "none"


@cache
def records() -> tuple[dict, ...]:
    """One JSON-ready record per angle, in the dictionary's order."""
    uji25 = set(angles.UJI25)
    coordinates = set(angles.MOT_HAND_COLUMNS) | set(angles.MOT_ARM_COLUMNS)
    return tuple(
        {
            "name": a.name,
            "label": a.label,
            "group": a.group,
            "joint": a.joint,
            "axis": a.axis,
            "units": UNITS,
            "positive": a.sign,
            "reference": _reference(a),
            "uji25": a.name in uji25,
            "opensim_coordinate": a.name if a.name in coordinates else None,
        }
        for a in angles.ALL_ANGLES
    )


def names() -> tuple[str, ...]:
    return tuple(a.name for a in angles.ALL_ANGLES)
