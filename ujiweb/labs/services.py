"""Writes on labs and memberships."""

from __future__ import annotations

from django.db import transaction
from django.utils.text import slugify

from ujiweb.labs import policy
from ujiweb.labs.models import Lab, Membership, Role


class LastManagerError(ValueError):
    """A lab must keep at least one manager."""


def create_lab(*, name: str, slug: str | None = None, creator=None) -> Lab:
    """Create a lab; ``creator`` (when given) becomes its manager."""
    with transaction.atomic():
        lab = Lab.objects.create(name=name.strip(), slug=slug or slugify(name)[:64])
        if creator is not None:
            Membership.objects.create(lab=lab, user=creator, role=Role.MANAGER)
    return lab


def add_member(*, lab: Lab, user, role: str = Role.VIEWER, by=None) -> Membership:
    """Add ``user`` to ``lab`` with ``role`` (or change their role). ``by`` must manage it.

    ``by=None`` is for administrative commands (the demo, the shell).
    """
    if by is not None:
        policy.require(by, policy.Action.MANAGE, lab)
    role = Role(role)
    with transaction.atomic():
        membership, created = Membership.objects.select_for_update().get_or_create(
            lab=lab, user=user, defaults={"role": role}
        )
        if not created and membership.role != role:
            _check_keeps_a_manager(lab, membership, new_role=role)
            membership.role = role
            membership.save(update_fields=["role"])
    return membership


def remove_member(*, lab: Lab, user, by=None) -> None:
    if by is not None:
        policy.require(by, policy.Action.MANAGE, lab)
    with transaction.atomic():
        membership = Membership.objects.select_for_update().filter(lab=lab, user=user).first()
        if membership is None:
            return
        _check_keeps_a_manager(lab, membership, new_role=None)
        membership.delete()


def _check_keeps_a_manager(lab: Lab, membership: Membership, *, new_role: str | None) -> None:
    if membership.role != Role.MANAGER or new_role == Role.MANAGER:
        return
    # Lock the managers' rows so two concurrent demotions cannot both pass this check.
    managers = list(
        Membership.objects.select_for_update().filter(lab=lab, role=Role.MANAGER).values("pk")
    )
    if len(managers) <= 1:
        raise LastManagerError(f"{lab.name} must keep at least one manager.")
