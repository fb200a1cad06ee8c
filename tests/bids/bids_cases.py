"""Recordings for the Motion-BIDS tests, from simulated sessions processed by the library."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from kinematics import pipeline
from kinematics.bids import (
    Author,
    DatasetInfo,
    Event,
    Participant,
    Recording,
    recording_from_capture,
    recording_from_task,
)
from kinematics.capture import Capture
from kinematics.simulate import simulate_session


@dataclass(frozen=True)
class Case:
    """One simulated session to put in a tree, as a subject, session and task."""

    subject: str
    session: str
    task: str
    hand: str
    omit_cmc34: bool
    events: bool
    seed: int = 0
    run: int | None = None
    gap: bool = False  # a short gap in one marker, filled by the processing
    grasp_type: int | None = None
    object_name: str = ""
    repetition: int | None = None
    date: str = ""
    protocol: str = ""
    lowpass_hz: float | None = None


INFO = DatasetInfo(
    name="Simulated grasps",
    licence_spdx="CC-BY-4.0",
    authors=(
        Author("Ana Pérez", "Universitat Jaume I", "0000-0002-1825-0097"),
        Author("B. Smith"),
    ),
    how_to_acknowledge="Cite the dataset as: Pérez A, Smith B (2026). Simulated grasps.",
    references_and_links=("https://example.org/protocol",),
    code_version="0.1.0",
    funding=("Grant PID2020-00000",),
    ethics=("Ethics committee of the university, approval 2020/01",),
    keywords=("hand", "kinematics"),
    doi="10.5281/zenodo.0000000",
    version="2",
    release_date="2026-12-01",
    acknowledgements="Contributing labs: Lab A, Lab B.",
    readme="Synthetic grasps of simulated hands, right and left.\n\nTwo labs.",
    changes="2 2026-12-01\n  - One session re-run.\n\n1 2026-11-01\n  - First version.",
    withdrawn_notice="1 session was withdrawn on 2026-11-20 (consent withdrawn).",
)

#: Every combination the validator must accept, in two trees.
MAPPED = (
    Case(
        "P_01 Ñ", "Día 1", "grasp ball", "right", omit_cmc34=False, events=True, seed=1,
        gap=True, grasp_type=1, object_name="Ball\t60 mm", repetition=1, date="2026-03-02",
        protocol="SHAP, part 1",
    ),
    Case(
        "P02", "s1", "grasp ball", "left", omit_cmc34=True, events=False, seed=2, run=1,
        grasp_type=33, repetition=1, date="2026-03-04", lowpass_hz=6.0,
    ),
    Case(
        "P02", "s1", "grasp ball", "left", omit_cmc34=True, events=False, seed=3, run=2,
        grasp_type=33, repetition=2, date="2026-03-04",
    ),
)  # fmt: skip
PLAIN = (
    Case("S1", "s1", "pinch", "right", omit_cmc34=True, events=False, seed=4),
    Case("S2", "s1", "pinch", "left", omit_cmc34=False, events=True, seed=5),
)


def participants(cases: tuple[Case, ...]) -> list[Participant]:
    codes = dict.fromkeys(c.subject for c in cases)
    return [
        Participant(
            code,
            sex="F" if i % 2 else "M",
            age_years=30.0 + i,
            handedness="R",
            hand_length_mm=185.5,
            hand_breadth_mm=None if i else 82.25,
        )  # fmt: skip
        for i, code in enumerate(codes)
    ]


def recording(case: Case, duration_s: float = 1.0) -> Recording:
    sim = simulate_session(
        seed=case.seed, hand=case.hand, omit_cmc34=case.omit_cmc34, duration_s=duration_s,
        noise_mm=0.2,
    )  # fmt: skip
    task = _with_gap(sim.task) if case.gap else sim.task
    options = pipeline.ProcessOptions(cmc34="auto", max_gap=10, lowpass_hz=case.lowpass_hz)
    result = pipeline.process_session(sim.ref1, sim.ref2, [task], options)
    n = sim.task.n_frames
    events = (Event("grasp start", n // 4), Event("release", 3 * n // 4)) if case.events else ()
    rec = recording_from_task(
        result.tasks[0],
        subject=case.subject,
        session=case.session,
        side=result.side,
        cmc34=str(result.report["cmc34"]),
        task_name=case.task,
        run=case.run,
        manufacturer="Vicon",
        events=events,
        label=f"{case.task}, seed {case.seed}",
    )
    return replace(
        rec,
        grasp_type=case.grasp_type,
        object_name=case.object_name,
        repetition=case.repetition,
        session_date=case.date,
        protocol=case.protocol,
        options=options,
    )


def reference(case: Case) -> Recording:
    """The case's Ref1 capture as a recording of markers only (no derived angles)."""
    sim = simulate_session(seed=case.seed, hand=case.hand, omit_cmc34=case.omit_cmc34)
    rec = recording_from_capture(
        sim.ref1,
        subject=case.subject,
        session=case.session,
        task_name="Ref 1",
        role="ref1",
        side=case.hand,
    )
    return replace(rec, session_date=case.date, protocol=case.protocol)


def _with_gap(capture: Capture) -> Capture:
    """``capture`` with PIP3 missing in frames 20 to 25 (6 frames: within max_gap)."""
    markers = []
    for ch in capture.markers:
        if ch.name == "PIP3":
            values = ch.values.copy()
            values[20:26] = np.nan
            ch = replace(ch, values=values)
        markers.append(ch)
    return replace(capture, markers=tuple(markers))


def recordings(cases: tuple[Case, ...], *, references: bool = False) -> Iterator[Recording]:
    for case in cases:
        yield recording(case)
    if references:
        yield reference(cases[0])
