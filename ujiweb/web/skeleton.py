"""The lines of the 3D view: which markers are joined, built from the library's marker names.

Every chain is read from :mod:`kinematics.markers`, so a renamed or added marker changes the
drawing with it. The lines are for the eye only (digit chains, the palm arches, the wrist
bar and the forearm); they are not the model's segment frames.
"""

from __future__ import annotations

from kinematics import markers


def _chain(names: tuple[str, ...]) -> list[tuple[str, str]]:
    return list(zip(names[:-1], names[1:], strict=True))


def segments() -> list[tuple[str, str]]:
    """Marker pairs, by canonical name; the 3D view drops pairs with a marker it lacks."""
    cmc1, mcp1a, mcp1b, ip1, ft1 = markers.THUMB
    wrc, wra, wrb, fra = markers.WRIST
    pairs = _chain((cmc1, mcp1a, ip1, ft1)) + [(mcp1a, mcp1b), (mcp1b, ip1)]
    for chain in markers.FINGER_MARKERS.values():
        pairs += _chain(chain)
    cmcs = tuple(markers.FINGER_MARKERS[f][0] for f in sorted(markers.FINGER_MARKERS))
    mcps = tuple(markers.FINGER_MARKERS[f][1] for f in sorted(markers.FINGER_MARKERS))
    pairs += _chain(cmcs) + _chain(mcps) + [(cmc1, cmcs[0])]
    pairs += [(wra, wrb), (wra, wrc), (wrc, wrb), (fra, wrc), (wrc, cmcs[0]), (wrc, cmcs[-1])]
    return pairs


def canonical(label: str) -> str:
    """A label as written to the .trc (``RWRC``) back to its canonical name (``WRC``)."""
    name = label.split(":")[-1].strip().upper()
    if len(name) > 1 and name[0] in "RL" and name[1:] in markers.WRIST:
        return name[1:]
    return name
