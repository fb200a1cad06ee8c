"""Reads for sharing: what a manager may share with, and a session's sharing in words."""

from __future__ import annotations

from django.db import models

from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.labs.models import Consortium, Lab
from ujiweb.studies.models import Release, Visibility


def share_targets(user, session) -> tuple[models.QuerySet[Lab], models.QuerySet[Consortium]]:
    """``(labs, consortia)`` the session's managers may share it with.

    Every other lab of the database (lab names are a directory, not data), and the consortia
    the owning lab belongs to. 403 for users who may not share the session.
    """
    policy.require(user, Action.SHARE, session)
    lab = session.subject.lab
    return (
        Lab.objects.exclude(pk=lab.pk).order_by("name"),
        Consortium.objects.filter(labs=lab).order_by("name"),
    )


def shared_with_shown(session, role: str | None) -> list[Lab] | None:
    """The labs ``session`` is shared with, by name, as shown to a reader whose role in its
    owning lab is ``role``; None for readers who may not learn them (policy.sees_share_list).
    The pages and the API both ask here."""
    if not policy.sees_share_list(role):
        return None
    return sorted(session.shared_with.all(), key=lambda x: x.name)


def describe(session, role: str | None) -> str:
    """The session's sharing in one sentence, as a reader whose role in its owning lab is
    ``role`` may read it, e.g. "Private to Hand Lab; public from 2027-01-01"."""
    lab = session.subject.lab
    if session.visibility == Visibility.LABS:
        shown = shared_with_shown(session, role)
        names = "chosen labs" if shown is None else ", ".join(x.name for x in shown)
        text = f"Shared by {lab.name} with {names}"
    elif session.visibility == Visibility.CONSORTIUM:
        text = f"Shared by {lab.name} with the consortium {session.consortium}"
    elif session.visibility == Visibility.PUBLIC:
        text = "Public"
    else:
        text = f"Private to {lab.name}"
    if session.embargo_until:
        to = (
            f"the consortium {session.consortium}"
            if session.release_to == Release.CONSORTIUM
            else "the public"
        )
        text += f"; visible to {to} from {session.embargo_until:%Y-%m-%d}"
    return text


def labs_by_id(ids) -> tuple[list[Lab], list]:
    """``(labs, unknown ids)`` for lab public ids sent by a client (the lab directory)."""
    found = list(Lab.objects.filter(public_id__in=list(ids)))
    known = {lab.public_id for lab in found}
    return found, [i for i in ids if i not in known]


def consortium_by_id(public_id) -> Consortium | None:
    return Consortium.objects.filter(public_id=public_id).first()


def consortia_of(user) -> models.QuerySet[Consortium]:
    """The consortia one of the user's labs belongs to, by name, with their labs loaded."""
    return (
        Consortium.objects.filter(labs__in=policy.labs(user, Action.VIEW))
        .distinct()
        .order_by("name")
        .prefetch_related("labs")
    )
