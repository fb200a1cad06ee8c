"""A session from files to angles: the library API the command line and the web workers use.

Typical use::

    from kinematics import pipeline
    ref1, ref2 = pipeline.read("ref1.csv"), pipeline.read("ref2.csv")
    tasks = [pipeline.read("grasp.csv")]
    problems = pipeline.check_session(ref1, ref2, tasks, options)   # before queuing
    result = pipeline.process_session(ref1, ref2, tasks, options)
    pipeline.write_outputs(result, "out/")                        # see kinematics.outputs

Each task is computed by :func:`kinematics.task.task_result`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from kinematics import __version__, cmc34, markers
from kinematics import angles as dictionary
from kinematics.arm import arm_angles
from kinematics.capture import Capture
from kinematics.errors import KinematicsInputError
from kinematics.frames import mirror
from kinematics.hand import HandReference, build_reference
from kinematics.options import SIDE
from kinematics.options import ProcessOptions as ProcessOptions  # part of this API
from kinematics.options import problems as options_problems
from kinematics.outputs import write_outputs as write_outputs  # part of this API
from kinematics.quality import usable
from kinematics.quality.session import session_quality, upload_findings
from kinematics.results import AngleTable as AngleTable
from kinematics.results import Problem as Problem
from kinematics.results import SessionResult as SessionResult
from kinematics.results import TaskResult as TaskResult
from kinematics.static import StaticPose, reduce_static
from kinematics.task import NEAR_GIMBAL_DEG as NEAR_GIMBAL_DEG  # named in docs/quality.md
from kinematics.task import Mapped, arm_mapping, task_result

SIDES = SIDE.values  # "auto", "right", "left"


def read(path: str | Path, *, name: str | None = None) -> Capture:
    """Read a Vicon CSV, C3D or TRC file (``name`` overrides the file name in messages)."""
    from kinematics.io import read_capture

    return read_capture(path, name=name)


def _check_options(options: ProcessOptions, rate_hz: float | None = None) -> None:
    found = options_problems(options, rate_hz=rate_hz)
    if found:
        raise KinematicsInputError(" ".join(found))


def _usable(roles: Sequence[tuple[str, Capture]]) -> list[Problem]:
    """Captures that hold nothing to compute (:mod:`kinematics.quality.usable`)."""
    return [Problem(c.source, m) for _, c in roles for m in usable.capture_problems(c)]


def _resolve_side(
    captures: Sequence[tuple[str, Capture]], options: ProcessOptions, profile: markers.MarkerProfile
) -> str:
    if options.side != "auto":
        return options.side
    sides = {c.source: markers.detect_side(c, profile=profile) for _, c in captures}
    first = captures[0][1].source
    for source, side in sides.items():
        if side != sides[first]:
            raise KinematicsInputError(
                f"{source}: the wrist markers say {side} hand, but {first} says "
                f"{sides[first]}; expected one side for the whole session"
            )
    return sides[first]


def _map(role: str, capture: Capture, side: str, profile: markers.MarkerProfile) -> Mapped:
    mm = markers.map_markers(capture, side=side, profile=profile)
    markers.require_markers(mm, markers.REQUIRED, source=capture.source, role=role)
    wrong_units = usable.hand_span_problem(capture.source, mm.points, capture.units)
    if wrong_units:
        raise KinematicsInputError(wrong_units)
    return Mapped(role, capture, mm)


def _roles(ref1: Capture, ref2: Capture, tasks: Sequence[Capture]) -> list[tuple[str, Capture]]:
    if not tasks:
        raise KinematicsInputError("no task capture given; expected at least one")
    return [("Ref1", ref1), ("Ref2", ref2), *(("task", t) for t in tasks)]


def check_session(
    ref1: Capture, ref2: Capture, tasks: Sequence[Capture], options: ProcessOptions
) -> list[Problem]:
    """Everything that would make :func:`process_session` refuse these captures.

    Each capture is checked on its own so that every file's problems are reported at once.
    """
    problems: list[Problem] = [Problem("options", m) for m in options_problems(options)]
    if problems:
        return problems
    try:
        profile = markers.load_profile(options.profile)
    except KinematicsInputError as exc:
        return [Problem("options", str(exc))]
    roles = _roles(ref1, ref2, tasks)
    problems = _usable(roles) + [
        Problem("options", m) for m in options_problems(options, rate_hz=ref1.rate_hz)
    ]
    if problems:
        return problems
    try:
        side = _resolve_side(roles, options, profile)
    except KinematicsInputError as exc:
        return [Problem(_source_of(exc, roles), str(exc))]
    mapped: list[Mapped] = []
    for role, capture in roles:
        try:
            mapped.append(_map(role, capture, side, profile))
        except KinematicsInputError as exc:
            problems.append(Problem(capture.source, str(exc)))
    for _role, capture in roles[2:]:
        if abs(capture.rate_hz - ref1.rate_hz) > 1e-6 * ref1.rate_hz:
            problems.append(
                Problem(
                    capture.source,
                    (
                        f"{capture.source}: frame rate {capture.rate_hz:g} Hz differs from Ref1 "
                        f"({ref1.source}, {ref1.rate_hz:g} Hz); expected every capture of a "
                        "session "
                        "at the same rate"
                    ),
                )
            )
        try:
            arm_angles(capture, side=side, mapping=arm_mapping(options))
        except KinematicsInputError as exc:
            problems.append(Problem(capture.source, str(exc)))
    if problems:
        return problems
    try:
        mode = cmc34.resolve_cmc34(options.cmc34, [m.map.points for m in mapped])
        pts = [cmc34.apply_cmc34(m.map.points, mode, source=m.capture.source)[0] for m in mapped]
        sources = [m.capture.source for m in mapped]
        found = upload_findings(
            (sources[0], pts[0]), (sources[1], pts[1]), list(zip(sources[2:], pts[2:], strict=True))
        )
        problems += [Problem(f.source, f.message, code=f.code) for f in found]
        # A reference refused for its posture or motion would only add a confusing message.
        if not any(f.code.startswith("reference.") for f in found):
            _reference(mapped, mode, side)
    except KinematicsInputError as exc:
        problems.append(Problem(_source_of(exc, roles), str(exc)))
    return problems


def _source_of(exc: Exception, roles: Sequence[tuple[str, Capture]]) -> str:
    text = str(exc)
    for _, c in roles:
        if text.startswith(c.source + ":"):
            return c.source
    return "session"


def _static_pose(m: Mapped, mode: str) -> StaticPose:
    points, _ = cmc34.apply_cmc34(m.map.points, mode, source=m.capture.source)
    return reduce_static(
        points, source=m.capture.source, role=m.role, required=markers.HAND_MARKERS
    )


def _reference(
    mapped: Sequence[Mapped], mode: str, side: str
) -> tuple[HandReference, StaticPose, StaticPose]:
    s1, s2 = _static_pose(mapped[0], mode), _static_pose(mapped[1], mode)
    p1, p2 = s1.pose, s2.pose
    if side == "left":
        p1, p2 = mirror(p1), mirror(p2)
    reference = build_reference(p1, p2, side=side, ref2_source=mapped[1].capture.source)
    return reference, s1, s2


def _task_names(tasks: Sequence[Capture]) -> list[str]:
    names: list[str] = []
    for t in tasks:
        stem = Path(t.source).stem or "task"
        candidate, k = stem, 2
        while candidate in names:
            candidate, k = f"{stem}_{k}", k + 1
        names.append(candidate)
    return names


def process_session(
    ref1: Capture,
    ref2: Capture,
    tasks: Sequence[Capture],
    options: ProcessOptions,
    *,
    input_checksums: Mapping[str, str] | None = None,
) -> SessionResult:
    """Compute the angles of every task. Raises KinematicsInputError on bad input.

    Parameters
    ----------
    ref1, ref2 : Capture
        Static reference captures (fingers, thumb).
    tasks : sequence of Capture
    options : ProcessOptions
    input_checksums : mapping of str to str, optional
        File name -> SHA-256, recorded in the report.
    """
    _check_options(options)
    profile = markers.load_profile(options.profile)
    roles = _roles(ref1, ref2, tasks)
    refused = _usable(roles)
    if refused:
        raise KinematicsInputError(refused[0].message)
    _check_options(options, rate_hz=ref1.rate_hz)
    side = _resolve_side(roles, options, profile)
    mapped = [_map(role, c, side, profile) for role, c in roles]
    mode = cmc34.resolve_cmc34(options.cmc34, [m.map.points for m in mapped])
    reference, s1, s2 = _reference(mapped, mode, side)
    results = tuple(
        task_result(m, reference, mode, side, options, name)
        for m, name in zip(mapped[2:], _task_names(tasks), strict=True)
    )
    r1, r2 = (cmc34.apply_cmc34(m.map.points, mode, source=m.capture.source)[0] for m in mapped[:2])
    quality = session_quality(
        (ref1.source, r1),
        (ref2.source, r2),
        [(s.source, w) for s in (s1, s2) for w in s.warnings],
        [(r.name, r.qc["quality"]) for r in results],  # type: ignore[misc]
    )
    report: dict[str, object] = {
        "code_version": __version__,
        "parameters": options.as_dict(),
        "side": side,
        "cmc34": mode,
        "input_checksums": dict(input_checksums or {}),
        "references": {"Ref1": s1.qc(), "Ref2": s2.qc()},
        "thumb": {
            "planarity": reference.thumb.planarity,
            "plane_rms_mm": reference.thumb.plane_rms_mm,
            "curl_deg": reference.thumb.curl_deg,
            "psi_deg": {k: float(np.degrees(v)) for k, v in reference.thumb.psi.items()},
        },
        "tasks": [r.qc for r in results],
        "quality": quality,
        "angles": dictionary.as_records(),
    }
    return SessionResult(side=side, reference=reference, tasks=results, report=report)
