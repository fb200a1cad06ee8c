"""Changing who may read a session: its visibility, the labs or consortium, the embargo."""

from __future__ import annotations

import datetime as dt
from collections.abc import Iterable

from django.db import transaction
from django.utils import timezone

from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.audit import services as audit
from ujiweb.audit.models import AuditAction
from ujiweb.labs.models import Consortium, Lab
from ujiweb.problems import Problem, Refused
from ujiweb.studies.models import Release, Visibility


def sharing_state(session) -> dict:
    """The session's sharing fields, JSON-ready (what the audit log records)."""
    return {
        "visibility": session.visibility,
        "shared_with": sorted(lab.name for lab in session.shared_with.all()),
        "consortium": session.consortium.name if session.consortium_id else None,
        "embargo_until": session.embargo_until.isoformat() if session.embargo_until else None,
        "release_to": session.release_to or None,
    }


def set_visibility(
    *,
    user,
    session,
    visibility: str,
    shared_with: Iterable[Lab] = (),
    consortium: Consortium | None = None,
    embargo_until: dt.date | None = None,
    release_to: str = "",
    via: str = "web",
):
    """Set who besides the owning lab reads ``session``; managers of that lab only.

    ``shared_with`` counts for ``visibility="labs"`` only, ``consortium`` for the consortium
    visibility or release. An embargo (a date and ``release_to``) is for private and
    lab-shared sessions. Raises Refused with one problem per wrong field.
    """
    policy.require(user, Action.SHARE, session)
    lab = session.subject.lab
    labs = [other for other in shared_with if other.pk != lab.pk]
    problems = _problems(lab, visibility, labs, consortium, embargo_until, release_to)
    if problems:
        raise Refused(problems)
    uses_consortium = Visibility.CONSORTIUM in (visibility, release_to)
    with transaction.atomic():
        before = sharing_state(session)
        session.visibility = visibility
        session.consortium = consortium if uses_consortium else None
        session.embargo_until = embargo_until
        session.release_to = release_to if embargo_until else ""
        session.save(update_fields=["visibility", "consortium", "embargo_until", "release_to"])
        session.shared_with.set(labs if visibility == Visibility.LABS else [])
        after = sharing_state(session)
        if after != before:
            audit.record(
                actor=user,
                lab=lab,
                action=AuditAction.VISIBILITY_CHANGED,
                object_type="session",
                object_id=session.public_id,
                object_label=str(session),
                via=via,
                details={"before": before, "after": after},
            )
    return session


def _problems(
    lab: Lab,
    visibility: str,
    labs: list[Lab],
    consortium: Consortium | None,
    embargo_until: dt.date | None,
    release_to: str,
) -> list[Problem]:
    out: list[Problem] = []

    def p(field: str, message: str) -> None:
        out.append(Problem(field, "", message))

    if visibility not in Visibility.values:
        choices = ", ".join(Visibility.values)
        p("visibility", f"Visibility must be one of {choices}; got {visibility!r}.")
        return out
    if visibility == Visibility.LABS and not labs:
        p("shared_with", "Choose at least one other lab to share the session with.")
    needs_consortium = Visibility.CONSORTIUM in (visibility, release_to)
    if needs_consortium and consortium is None:
        p("consortium", "Choose the consortium to share the session with.")
    elif needs_consortium and not consortium.labs.filter(pk=lab.pk).exists():
        p(
            "consortium",
            f"{lab.name} is not a member of the consortium {consortium.name}; share with a "
            "consortium your lab belongs to.",
        )
    if embargo_until is None:
        if release_to:
            p("embargo_until", "Give the date on which the embargo ends.")
        return out
    if visibility not in (Visibility.PRIVATE, Visibility.LABS):
        p(
            "embargo_until",
            "An embargo is for a private session or one shared with chosen labs; this one "
            "is already visible to more.",
        )
    if release_to not in Release.values:
        p(
            "release_to",
            "Say whether the session goes to the consortium or the public when the embargo ends.",
        )
    if embargo_until <= timezone.localdate():
        p(
            "embargo_until",
            f"The embargo date {embargo_until:%Y-%m-%d} is not in the future; choose a later "
            "date, or set the visibility directly.",
        )
    return out
