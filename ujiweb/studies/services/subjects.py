"""Subjects: creating one in a lab and changing its fields, both checked the same way."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, fields, replace

from django.db import IntegrityError, transaction

from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.labs.models import Lab
from ujiweb.problems import Problem, Refused
from ujiweb.studies.models import Handedness, Sex, Subject


@dataclass(frozen=True)
class SubjectSpec:
    """A subject to create along with a session (the "create" branch of the form)."""

    code: str
    sex: str = Sex.UNSPECIFIED
    birth_year: int | None = None
    age_years: int | None = None
    handedness: str = Handedness.UNSPECIFIED
    hand_length_mm: float | None = None
    hand_breadth_mm: float | None = None
    notes: str = ""


_SUBJECT_FIELDS = tuple(f.name for f in fields(SubjectSpec))


def subject_problems(spec: SubjectSpec) -> list[Problem]:
    """What is wrong with ``spec`` (empty when nothing is)."""

    def p(message: str) -> Problem:
        return Problem("subject", "", message)

    out: list[Problem] = []
    code = spec.code.strip()
    if not code:
        out.append(p("Give the subject a code (a pseudonym, not a name)."))
    elif len(code) > 64:
        out.append(p(f"The subject code is {len(code)} characters long; at most 64 are kept."))
    if spec.sex not in Sex.values:
        out.append(p(f"Sex must be one of {', '.join(Sex.values)}; got {spec.sex!r}."))
    if spec.handedness not in Handedness.values:
        out.append(
            p(f"Handedness must be one of {', '.join(Handedness.values)}; got {spec.handedness!r}.")
        )
    if spec.birth_year is not None and not 1900 <= spec.birth_year <= dt.date.today().year:
        out.append(p(f"The birth year {spec.birth_year} is not plausible."))
    if spec.age_years is not None and not 0 <= spec.age_years <= 130:
        out.append(p(f"The age {spec.age_years} is not plausible."))
    for name, label in (("hand_length_mm", "hand length"), ("hand_breadth_mm", "hand breadth")):
        value = getattr(spec, name)
        if value is not None and not 0 < value < 1000:
            out.append(
                p(f"The {label} must be in millimetres, above 0 and below 1000; got {value}.")
            )
    return out


def create_subject(*, user, lab: Lab, spec: SubjectSpec) -> Subject:
    """Create a subject in ``lab``; raises Refused on bad fields or a taken code."""
    policy.require(user, Action.CONTRIBUTE, lab)
    problems = subject_problems(spec)
    if problems:
        raise Refused(problems)
    try:
        with transaction.atomic():
            return insert_subject(user, lab, spec)
    except IntegrityError:
        raise Refused([code_taken(spec.code)]) from None


def update_subject(*, user, subject: Subject, **changes) -> Subject:
    """Change the fields of ``subject`` named in ``changes`` (those of SubjectSpec)."""
    policy.require(user, Action.CONTRIBUTE, subject)
    unknown = set(changes) - set(_SUBJECT_FIELDS)
    if unknown:
        raise TypeError(f"Unknown subject fields: {', '.join(sorted(unknown))}")
    current = SubjectSpec(**{name: getattr(subject, name) for name in _SUBJECT_FIELDS})
    spec = replace(current, **changes)
    problems = subject_problems(spec)
    if problems:
        raise Refused(problems)
    for name in _SUBJECT_FIELDS:
        setattr(subject, name, getattr(spec, name))
    subject.code = spec.code.strip()
    try:
        with transaction.atomic():
            subject.save()
    except IntegrityError:
        raise Refused([code_taken(spec.code)]) from None
    return subject


def insert_subject(user, lab: Lab, spec: SubjectSpec) -> Subject:
    """The new row of a ``spec`` already checked, and of a user already allowed to add it."""
    values = {name: getattr(spec, name) for name in _SUBJECT_FIELDS}
    values["code"] = spec.code.strip()
    return Subject.objects.create(lab=lab, created_by=user, **values)


def code_taken(code: str) -> Problem:
    return Problem(
        "subject", "", f"A subject with code {code.strip()!r} already exists in this lab."
    )
