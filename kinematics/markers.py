"""Canonical hand marker names, and mapping a capture's labels onto them.

Names inside the library are side-free: the thumb (``CMC1 MCP1A MCP1B IP1 FT1``), the fingers
``CMCf MCPf PIPf DIPf FTf`` for f = 2..5, and the wrist/forearm markers ``WRC WRA WRB FRA``
(wrist centre, radial and ulnar wrist bar ends, forearm). Files and outputs carry the side on
the wrist markers (``RWRC``/``LWRC``); :func:`display_name` gives that spelling back.

Matching a label to a canonical name
------------------------------------
1. The subject prefix (text before the first colon, e.g. ``Daphnee:``) selects the subject
   and is dropped; case and surrounding spaces are ignored.
2. The remaining name is looked up as it is, then, when it starts with the session's side
   letter (``R`` for a right hand, ``L`` for a left one), once more without that letter. Each
   lookup tries the profile's aliases first, then the canonical names. So ``RCMC2`` is
   ``CMC2`` in a right-hand session and is not matched in a left one, ``RWRA`` is ``WRA`` of
   a right hand, and a bare ``WRA`` is taken as the session side's.
3. ``RFIN``/``LFIN`` (the Vicon Upper Limb finger marker, on the third knuckle) is taken as
   ``MCP3`` when the subject has no label that matches ``MCP3`` itself.

A marker-set profile is a small alias table, JSON or TOML::

    {"name": "mylab", "description": "...", "aliases": {"THUMB_CMC": "CMC1", ...}}

Its labels are written without subject prefix and without side letter (rule 2 removes the
side letter before the second lookup); its targets are canonical names. The built-in
profiles live in ``kinematics/profiles/``: ``uji`` (the canonical names; the default) and
``vicon-hand-long`` (long anatomical labels such as ``INDEX_MCP``).
"""

from __future__ import annotations

import difflib
import json
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from kinematics.capture import Capture, Channel
from kinematics.errors import KinematicsInputError

THUMB: tuple[str, ...] = ("CMC1", "MCP1A", "MCP1B", "IP1", "FT1")
FINGER_MARKERS: dict[int, tuple[str, ...]] = {
    f: (f"CMC{f}", f"MCP{f}", f"PIP{f}", f"DIP{f}", f"FT{f}") for f in range(2, 6)
}
WRIST: tuple[str, ...] = ("WRC", "WRA", "WRB", "FRA")
HAND_MARKERS: tuple[str, ...] = (
    THUMB + tuple(m for f in range(2, 6) for m in FINGER_MARKERS[f]) + WRIST
)
OPTIONAL: tuple[str, ...] = ("CMC3", "CMC4")
REQUIRED: tuple[str, ...] = tuple(m for m in HAND_MARKERS if m not in OPTIONAL)

SIDES: tuple[str, ...] = ("right", "left")
DEFAULT_PROFILE = "uji"

_SIDE_LETTER = {"right": "R", "left": "L"}
_DIGIT_MARKERS = frozenset(m for m in HAND_MARKERS if m not in WRIST)
_CANONICAL = frozenset(HAND_MARKERS)
_FIN = "FIN"


@dataclass(frozen=True)
class MarkerProfile:
    """A lab's marker labels mapped to canonical names.

    Attributes
    ----------
    name : str
        Profile name, as reported in QC output.
    aliases : dict of str to str
        Upper-case label (no subject prefix, no side letter) -> canonical name.
    """

    name: str
    aliases: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class MarkerMap:
    """The canonical markers of one capture.

    Attributes
    ----------
    side : str
        ``"right"`` or ``"left"``.
    subject : str
        Subject prefix of the chosen subject (``""`` when the labels have none).
    points : dict of str to ndarray, shape (n_frames, 3)
        Canonical name -> positions in mm (float64, NaN where missing), in the order of
        :data:`HAND_MARKERS`: read-only views of the capture's arrays (no copy).
    labels : dict of str to str
        Canonical name -> the label as the file has it.
    unmatched : tuple of str
        Labels of the chosen subject that match no canonical name.
    profile : str
        Name of the marker-set profile used.
    """

    side: str
    subject: str
    points: dict[str, np.ndarray]
    labels: dict[str, str]
    unmatched: tuple[str, ...]
    profile: str = DEFAULT_PROFILE


def display_name(name: str, side: str) -> str:
    """Spelling of a canonical name in files: ``WRC`` -> ``RWRC``/``LWRC``, others unchanged."""
    _check_side(side, allow_auto=False)
    return _SIDE_LETTER[side] + name if name in WRIST else name


# --- profiles -----------------------------------------------------------------------------


def builtin_profiles() -> tuple[str, ...]:
    """Names of the profiles shipped in ``kinematics/profiles/``."""
    folder = resources.files("kinematics").joinpath("profiles")
    return tuple(
        sorted(p.name[: -len(".json")] for p in folder.iterdir() if p.name.endswith(".json"))
    )


def load_profile(name_or_path: str | None) -> MarkerProfile:
    """Load a marker-set profile: a built-in name, a ``.json``/``.toml`` file, or None (uji).

    Raises
    ------
    KinematicsInputError
        Unknown name, unreadable file, or a table that is not ``{"aliases": {label: name}}``
        with canonical target names.
    """
    name = DEFAULT_PROFILE if name_or_path is None else str(name_or_path)
    known = builtin_profiles()
    expected = f"expected a built-in profile ({', '.join(known)}) or the path of a .json/.toml file"
    if name in known:
        text = resources.files("kinematics").joinpath("profiles", f"{name}.json").read_text()
        return _parse_profile(text, where=f"marker-set profile '{name}'", fmt="json", stem=name)
    path = Path(name)
    if path.suffix.lower() not in (".json", ".toml"):
        raise KinematicsInputError(f"marker-set profile '{name}': unknown ({expected})")
    if not path.is_file():
        raise KinematicsInputError(f"marker-set profile '{name}': file not found ({expected})")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise KinematicsInputError(
            f"marker-set profile '{name}': cannot be read as UTF-8 text ({exc})"
        ) from exc
    return _parse_profile(
        text, where=f"marker-set profile '{path.name}'", fmt=path.suffix[1:].lower(), stem=path.stem
    )


def _parse_profile(text: str, *, where: str, fmt: str, stem: str) -> MarkerProfile:
    shape = 'expected {"name": "...", "aliases": {"their label": "CANONICAL", ...}}'
    try:
        data = tomllib.loads(text) if fmt == "toml" else json.loads(text)
    except json.JSONDecodeError as exc:
        raise KinematicsInputError(
            f"{where}: not valid JSON at line {exc.lineno} ({exc.msg}); {shape}"
        ) from exc
    except tomllib.TOMLDecodeError as exc:
        raise KinematicsInputError(f"{where}: not valid TOML ({exc}); {shape}") from exc
    if not isinstance(data, dict) or not isinstance(data.get("aliases"), dict):
        raise KinematicsInputError(f"{where}: no 'aliases' table; {shape}")
    extra = sorted(set(data) - {"name", "description", "aliases"})
    if extra:
        raise KinematicsInputError(
            f"{where}: unknown key(s) {', '.join(extra)}; expected only name, description, aliases"
        )
    name = data.get("name", stem)
    if not isinstance(name, str) or not name.strip():
        raise KinematicsInputError(f"{where}: 'name' must be a non-empty string; found {name!r}")
    aliases: dict[str, str] = {}
    for label, target in data["aliases"].items():
        if not isinstance(target, str) or target.strip().upper() not in _CANONICAL:
            raise KinematicsInputError(
                f"{where}: alias '{label}' maps to {target!r}; expected one of the canonical "
                f"names ({', '.join(HAND_MARKERS)})"
            )
        key = label.strip().upper()
        if not key or ":" in key:
            raise KinematicsInputError(
                f"{where}: alias label {label!r}; expected a label without subject prefix"
            )
        canon = target.strip().upper()
        if aliases.get(key, canon) != canon:
            raise KinematicsInputError(
                f"{where}: label '{label}' maps to both {aliases[key]} and {canon} "
                "(labels are matched ignoring case)"
            )
        aliases[key] = canon
    return MarkerProfile(name=name.strip(), aliases=aliases)


def _as_profile(profile: MarkerProfile | str | None) -> MarkerProfile:
    return profile if isinstance(profile, MarkerProfile) else load_profile(profile)


# --- matching -----------------------------------------------------------------------------


def _check_side(side: str, *, allow_auto: bool) -> None:
    allowed = ("auto", *SIDES) if allow_auto else SIDES
    if side not in allowed:
        raise KinematicsInputError(
            f"side option: expected one of {', '.join(allowed)}; found {side!r}"
        )


def _lookup(name: str, aliases: Mapping[str, str]) -> str | None:
    if name in aliases:
        return aliases[name]
    if name in _CANONICAL:
        return name
    return None


def _match(name: str, letter: str, aliases: Mapping[str, str]) -> str | None:
    """Canonical name for an upper-case, prefix-free label; ``_FIN`` for RFIN/LFIN."""
    found = _lookup(name, aliases)
    if found is None and len(name) > 1 and name.startswith(letter):
        rest = name[1:]
        found = _lookup(rest, aliases)
        if found is None and rest == _FIN:
            return _FIN
    return found


def _norm(text: str) -> str:
    return text.strip().upper()


def detect_side(capture: Capture, *, profile: MarkerProfile | str | None = None) -> str:
    """``"right"`` or ``"left"``, from the side letter of the wrist/forearm marker labels.

    A label counts for a side when it is that side's letter followed by a wrist marker name
    (``RWRA``, ``LFRA``...) or by a profile label that maps to a wrist marker.

    Raises
    ------
    KinematicsInputError
        No such label, or labels of both sides.
    """
    aliases = _as_profile(profile).aliases
    found: dict[str, list[str]] = {"right": [], "left": []}
    for ch in capture.markers:
        name = _norm(ch.name)
        for side, letter in _SIDE_LETTER.items():
            if len(name) > 1 and name.startswith(letter) and _lookup(name[1:], aliases) in WRIST:
                found[side].append(ch.label)
    wanted = "/".join(display_name(m, "right") for m in WRIST)
    if found["right"] and found["left"]:
        raise KinematicsInputError(
            f"{capture.source}: cannot tell the hand's side: found right wrist markers "
            f"({', '.join(found['right'])}) and left ones ({', '.join(found['left'])}); "
            "expected one side, or give the side explicitly"
        )
    for side in SIDES:
        if found[side]:
            return side
    labels = ", ".join(ch.label for ch in capture.markers[:12]) or "no marker at all"
    more = ", ..." if len(capture.markers) > 12 else ""
    raise KinematicsInputError(
        f"{capture.source}: cannot tell the hand's side: expected wrist markers {wanted} "
        f"(or with L for a left hand); found {labels}{more}; give the side explicitly"
    )


@dataclass(frozen=True)
class _SubjectMatch:
    subject: str
    matched: dict[str, list[Channel]]
    fin: list[Channel]
    unmatched: list[Channel]

    @property
    def score(self) -> int:
        extra = 1 if self.fin and "MCP3" not in self.matched else 0
        return len(self.matched) + extra


def _match_subject(
    subject: str, channels: Sequence[Channel], letter: str, aliases: Mapping[str, str]
) -> _SubjectMatch:
    matched: dict[str, list[Channel]] = {}
    fin: list[Channel] = []
    unmatched: list[Channel] = []
    for ch in channels:
        canon = _match(_norm(ch.name), letter, aliases)
        if canon is None:
            unmatched.append(ch)
        elif canon == _FIN:
            fin.append(ch)
        else:
            matched.setdefault(canon, []).append(ch)
    return _SubjectMatch(subject, matched, fin, unmatched)


def map_markers(
    capture: Capture,
    *,
    side: str = "auto",
    profile: MarkerProfile | str | None = None,
) -> MarkerMap:
    """Find the canonical hand markers of a capture.

    Parameters
    ----------
    capture : Capture
        Marker values of shape (n_frames, 3), mm.
    side : {"auto", "right", "left"}
        ``"auto"`` uses :func:`detect_side`.
    profile : MarkerProfile, str or None
        A loaded profile, a profile name or file path, or None for ``uji``.

    Returns
    -------
    MarkerMap
        Of the subject with the most matched hand markers (other subjects are ignored).

    Raises
    ------
    KinematicsInputError
        Bad side, two labels for one canonical name, two subjects equally good, or a marker
        whose values are not (n_frames, 3).
    """
    _check_side(side, allow_auto=True)
    prof = _as_profile(profile)
    if side == "auto":
        side = detect_side(capture, profile=prof)
    letter = _SIDE_LETTER[side]

    by_subject: dict[str, list[Channel]] = {}
    for ch in capture.markers:
        by_subject.setdefault(ch.subject, []).append(ch)
    matches = [_match_subject(s, chs, letter, prof.aliases) for s, chs in by_subject.items()]
    if not matches:
        return MarkerMap(side, "", {}, {}, (), prof.name)
    best = max(m.score for m in matches)
    top = [m for m in matches if m.score == best]
    if best > 0 and len(top) > 1:
        names = " and ".join(f"'{m.subject}'" for m in top)
        raise KinematicsInputError(
            f"{capture.source}: subjects {names} both carry {best} hand markers; expected "
            "one subject with hand markers per file"
        )
    chosen = top[0]

    selected: dict[str, Channel] = {}
    for canon, chs in chosen.matched.items():
        if len(chs) > 1:
            raise KinematicsInputError(
                f"{capture.source}: labels {' and '.join(repr(c.label) for c in chs)} both "
                f"map to marker {display_name(canon, side)}; expected one label per marker"
            )
        selected[canon] = chs[0]
    unmatched = list(chosen.unmatched)
    if "MCP3" in selected:
        unmatched.extend(chosen.fin)
    elif len(chosen.fin) > 1:
        raise KinematicsInputError(
            f"{capture.source}: labels {' and '.join(repr(c.label) for c in chosen.fin)} both "
            "map to marker MCP3; expected one label per marker"
        )
    elif chosen.fin:
        selected["MCP3"] = chosen.fin[0]

    points: dict[str, np.ndarray] = {}
    labels: dict[str, str] = {}
    for canon in HAND_MARKERS:
        if canon not in selected:
            continue
        ch = selected[canon]
        values = np.asarray(ch.values, dtype=np.float64).view()
        values.flags.writeable = False  # a view of the capture: protect it
        if values.shape != (capture.n_frames, 3):
            raise KinematicsInputError(
                f"{capture.source}: marker {ch.label!r} has values of shape {values.shape}; "
                f"expected ({capture.n_frames}, 3)"
            )
        points[canon] = values
        labels[canon] = ch.label
    order = {ch.label: i for i, ch in enumerate(capture.markers)}
    unmatched_labels = tuple(c.label for c in sorted(unmatched, key=lambda c: order[c.label]))
    return MarkerMap(side, chosen.subject, points, labels, unmatched_labels, prof.name)


def require_markers(mm: MarkerMap, names: Sequence[str], *, source: str, role: str) -> None:
    """Refuse a capture that lacks any of ``names`` (canonical).

    The message names the file, the role (``Ref1``, ``Ref2``, ``task``), the missing
    markers, what was expected, and unmatched labels of the file that look like them.

    Raises
    ------
    KinematicsInputError
    """
    missing = [n for n in names if n not in mm.points]
    if not missing:
        return
    shown = [display_name(n, mm.side) for n in missing]
    what = (
        f"the {len(REQUIRED)} required hand markers"
        if set(names) == set(REQUIRED)
        else f"{len(names)} markers"
    )
    expected = ", ".join(display_name(n, mm.side) for n in names)
    subject = f" of subject '{mm.subject}'" if mm.subject else ""
    head = (
        f"marker {shown[0]} is missing"
        if len(shown) == 1
        else f"markers {', '.join(shown)} are missing"
    )
    found = len(names) - len(missing)
    message = (
        f"{source}: {role} {head} (expected {what}: {expected}; found {found} of them{subject}"
    )
    by_name = {_norm(label.split(":", 1)[-1]): label for label in mm.unmatched}
    close: list[str] = []
    for name in shown[:3]:
        for cand in difflib.get_close_matches(name, list(by_name), n=3, cutoff=0.6):
            if by_name[cand] not in close:
                close.append(by_name[cand])
    if close:
        message += f"; unmatched labels that look close: {', '.join(close)}"
    raise KinematicsInputError(message + ")")
