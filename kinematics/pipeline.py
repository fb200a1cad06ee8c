"""A session from files to angles: the library API the command line and the web workers use.

Typical use::

    from kinematics import pipeline
    ref1, ref2 = pipeline.read("ref1.csv"), pipeline.read("ref2.csv")
    tasks = [pipeline.read("grasp.csv")]
    problems = pipeline.check_session(ref1, ref2, tasks, options)   # before queuing
    result = pipeline.process_session(ref1, ref2, tasks, options)
    pipeline.write_outputs(result, "out/")                        # see kinematics.outputs
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from kinematics import __version__, cmc34, gaps, markers
from kinematics import angles as dictionary
from kinematics.arm import ArmMapping, arm_angles
from kinematics.capture import Capture
from kinematics.errors import KinematicsInputError
from kinematics.frames import mirror
from kinematics.hand import (
    JOINT_MARKERS,
    JOINTS,
    HandAngles,
    HandReference,
    angle_names,
    build_reference,
)
from kinematics.hand import hand_angles as compute_hand_angles
from kinematics.options import SIDE
from kinematics.options import ProcessOptions as ProcessOptions  # part of this API
from kinematics.options import problems as options_problems
from kinematics.outputs import write_outputs as write_outputs  # part of this API
from kinematics.quality import WARN, Finding
from kinematics.quality.session import session_quality, task_quality, upload_findings
from kinematics.results import AngleTable as AngleTable
from kinematics.results import Problem as Problem
from kinematics.results import SessionResult as SessionResult
from kinematics.results import TaskResult as TaskResult
from kinematics.static import StaticPose, reduce_static

SIDES = SIDE.values  # "auto", "right", "left"
#: |Ab/Ad| (degrees) past which a frame is reported as near the ZXY singularity.
NEAR_GIMBAL_DEG = 85.0


def read(path: str | Path, *, name: str | None = None) -> Capture:
    """Read a Vicon CSV, C3D or TRC file (``name`` overrides the file name in messages)."""
    from kinematics.io import read_capture

    return read_capture(path, name=name)


def _check_options(options: ProcessOptions) -> None:
    found = options_problems(options)
    if found:
        raise KinematicsInputError(" ".join(found))


@dataclass(frozen=True)
class _Mapped:
    role: str
    capture: Capture
    map: markers.MarkerMap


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


def _map(role: str, capture: Capture, side: str, profile: markers.MarkerProfile) -> _Mapped:
    mm = markers.map_markers(capture, side=side, profile=profile)
    markers.require_markers(mm, markers.REQUIRED, source=capture.source, role=role)
    return _Mapped(role, capture, mm)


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
    try:
        side = _resolve_side(roles, options, profile)
    except KinematicsInputError as exc:
        return [Problem(_source_of(exc, roles), str(exc))]
    mapped: list[_Mapped] = []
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
            arm_angles(capture, side=side, mapping=_arm_mapping(options))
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


def _arm_mapping(options: ProcessOptions) -> ArmMapping:
    if not options.arm_mapping:
        return ArmMapping()
    return ArmMapping.from_dict({k: list(v) for k, v in options.arm_mapping.items()})


def _static_pose(m: _Mapped, mode: str) -> StaticPose:
    points, _ = cmc34.apply_cmc34(m.map.points, mode, source=m.capture.source)
    return reduce_static(
        points, source=m.capture.source, role=m.role, required=markers.HAND_MARKERS
    )


def _reference(
    mapped: Sequence[_Mapped], mode: str, side: str
) -> tuple[HandReference, StaticPose, StaticPose]:
    s1, s2 = _static_pose(mapped[0], mode), _static_pose(mapped[1], mode)
    p1, p2 = s1.pose, s2.pose
    if side == "left":
        p1, p2 = mirror(p1), mirror(p2)
    reference = build_reference(p1, p2, side=side, ref2_source=mapped[1].capture.source)
    return reference, s1, s2


def _prepare_task(
    m: _Mapped, mode: str, options: ProcessOptions
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, object]]:
    """Gap-filled (and filtered) canonical markers of a task, fill masks and marker QC."""
    names = [n for n in markers.HAND_MARKERS if n in m.map.points]
    filled_pts, missing_raw = gaps.stack_markers([m.map.points[n] for n in names])
    missing, longest = gaps.gap_stats(missing_raw)
    filled_mask = gaps.fill_in_place(filled_pts, missing_raw, options.max_gap)
    # The filter keeps missing samples missing and adds none, so this holds after it too.
    left = (missing_raw & ~filled_mask).sum(axis=0)
    if options.lowpass_hz:
        from scipy.ndimage import binary_dilation  # only filtered runs need it (start-up time)

        filled_pts = gaps.lowpass(filled_pts, m.capture.rate_hz, options.lowpass_hz)
        if filled_mask.any():
            # The filter spreads a filled sample over its neighbours: flag those too, over
            # about half a cutoff period each side (where the zero-lag response has decayed).
            reach = int(np.ceil(m.capture.rate_hz / (2.0 * options.lowpass_hz)))
            structure = np.ones((2 * reach + 1, 1), dtype=bool)
            filled_mask = binary_dilation(filled_mask, structure=structure)
    points = {n: filled_pts[:, i] for i, n in enumerate(names)}
    masks = {n: filled_mask[:, i] for i, n in enumerate(names)}
    filled_frames = filled_mask.sum(axis=0)
    qc_markers = [
        {
            "name": n,
            "label": m.map.labels.get(n, ""),
            "missing_frames": int(missing[i]),
            "longest_gap": int(longest[i]),
            "filled_frames": int(filled_frames[i]),
            "missing_after_fill": int(left[i]),
        }
        for i, n in enumerate(names)
    ]
    # Only the CMC markers enter the interpolation: pass those, keep the others as they are.
    cmc: dict[str, np.ndarray] = {
        k: points[k] for k in ("CMC2", "CMC3", "CMC4", "CMC5") if k in points
    }
    cmc, provenance = cmc34.apply_cmc34(cmc, mode, source=m.capture.source)
    points.update(cmc)
    for n in ("CMC3", "CMC4"):
        if provenance.get(n) == "interpolated":
            masks[n] = masks["CMC2"] | masks["CMC5"]
    return points, masks, {"markers": qc_markers, "cmc34": provenance}


def _task_result(
    m: _Mapped, reference: HandReference, mode: str, side: str, options: ProcessOptions, name: str
) -> TaskResult:
    capture = m.capture
    points, masks, qc = _prepare_task(m, mode, options)
    arm = arm_angles(capture, side=side, subject=m.map.subject, mapping=_arm_mapping(options))
    table, hand = _angle_table(capture, points, masks, arm, reference, mirror=side == "left")
    mot = table.mot_columns
    columns = dict(zip(table.names, table.values.T, strict=True))
    fills = dict(zip(table.names, table.filled.T, strict=True))
    singular, near, warnings = _gimbal_qc(capture.source, hand)
    checked = task_quality(
        points,
        frames=table.frames,
        source=capture.source,
        raw_points=m.map.points,
        ref1_pose=reference.ref1_pose,
        ref2_pose=reference.ref2_pose,
        posture=reference.posture,
        angle_names=table.names,
        angle_values=table.values,
        missing_frames={str(q["name"]): int(q["missing_frames"]) for q in qc["markers"]},  # type: ignore[attr-defined]
        derived=[k for k, how in qc["cmc34"].items() if how == "interpolated"],  # type: ignore[attr-defined]
        extra=[Finding("task.gimbal", WARN, capture.source, w) for w in warnings],
    )
    table = replace(table, flags=checked.flags)
    qc.update(
        {
            "name": name,
            "source": capture.source,
            "n_frames": capture.n_frames,
            "rate_hz": capture.rate_hz,
            "first_frame": capture.first_frame,
            "subject": m.map.subject,
            "wrist_source": "vicon" if arm else "uji",
            "arm_outputs": bool(arm),
            "gimbal_frames": singular,
            "near_gimbal_frames": near,
            "angles_missing_frames": {c: int(np.isnan(columns[c]).sum()) for c in mot},
            "angles_filled_frames": {c: int(fills[c].sum()) for c in mot},
            "unmatched_labels": list(m.map.unmatched),
            "quality": checked.summary(table.frames),
        }
    )
    qc["warnings"] = warnings
    return TaskResult(name=name, capture=capture, angles=table, markers=points, filled=masks, qc=qc)


def _angle_table(
    capture: Capture,
    points: Mapping[str, np.ndarray],
    masks: Mapping[str, np.ndarray],
    arm: Mapping[str, np.ndarray],
    reference: HandReference,
    *,
    mirror: bool,
) -> tuple[AngleTable, HandAngles]:
    """The task's angle table: the arm (or UJI wrist) columns, then every hand angle.

    The hand angles are computed straight into their rows of one column-major table.
    """
    n = capture.n_frames
    lead = [c for c in dictionary.MOT_ARM_COLUMNS if c in arm] or [
        "wrist_flexion",
        "wrist_deviation",
    ]
    rows = np.empty((len(lead) + 3 * len(JOINTS), n))
    hand_rows = rows[len(lead) :].reshape(len(JOINTS), 3, n)
    hand = compute_hand_angles(points, reference, mirror=mirror, out=hand_rows)
    names: list[str] = []
    fills: list[np.ndarray] = []
    no_fill = np.zeros(n, dtype=bool)
    for i, col in enumerate(lead):
        if arm:
            rows[i] = arm[col]
            fills.append(no_fill)
        else:
            # No Upper Limb outputs: the .mot wrist coordinates come from the UJI wrist.
            rows[i] = hand.values[f"uji_{col}"]
            fills.append(_joint_fill("WRIST", masks, n))
        names.append(col)
    for joint, _, _, _ in JOINTS:
        flag = _joint_fill(joint, masks, n)
        for col in angle_names(joint):
            names.append(col)
            fills.append(flag)
    mot = tuple(c for c in dictionary.MOT_ARM_COLUMNS if c in names) + dictionary.MOT_HAND_COLUMNS
    frames = np.asarray(capture.frames)
    table = AngleTable(
        frames=frames,
        time=(frames - capture.first_frame) / capture.rate_hz,
        names=tuple(names),
        values=rows.T,
        filled=np.stack(fills).T,
        mot_columns=mot,
    )
    return table, hand


def _gimbal_qc(source: str, hand: HandAngles) -> tuple[dict[str, int], dict[str, int], list[str]]:
    """Frames at and near the ZXY singularity per joint, and the warnings about them."""
    singular = {j: int(s.sum()) for j, s in hand.singular.items() if s.any()}
    # Within a few degrees of alpha = ±90° the ZXY sequence hardly separates F/E from axial
    # rotation: count those frames so a reader can doubt them (none occur on real hands).
    near = {
        j: int(k)
        for j, _, _, _ in JOINTS
        if (k := np.count_nonzero(np.abs(hand.values[angle_names(j)[1]]) > NEAR_GIMBAL_DEG))
    }
    warnings = [
        f"{source}: joint {j} reached the ZXY singularity in {k} frames; "
        "axial rotation set to 0 there"
        for j, k in singular.items()
    ] + [
        f"{source}: joint {j} is within {90 - NEAR_GIMBAL_DEG:g} degrees of the ZXY "
        f"singularity in {k} frames; its flexion and axial rotation are poorly separated there"
        for j, k in near.items()
    ]
    return singular, near, warnings


def _joint_fill(joint: str, masks: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    flag = np.zeros(n, dtype=bool)
    for marker in JOINT_MARKERS[joint]:
        if marker in masks:
            flag |= masks[marker]
    return flag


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
    side = _resolve_side(roles, options, profile)
    mapped = [_map(role, c, side, profile) for role, c in roles]
    mode = cmc34.resolve_cmc34(options.cmc34, [m.map.points for m in mapped])
    reference, s1, s2 = _reference(mapped, mode, side)
    results = tuple(
        _task_result(m, reference, mode, side, options, name)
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
            "curl_deg": reference.thumb.curl_deg,
            "psi_deg": {k: float(np.degrees(v)) for k, v in reference.thumb.psi.items()},
        },
        "tasks": [r.qc for r in results],
        "quality": quality,
        "angles": dictionary.as_records(),
    }
    return SessionResult(side=side, reference=reference, tasks=results, report=report)
