"""Writes on labs and memberships. Member changes made by a manager go to the audit log."""

from __future__ import annotations

from django.contrib.auth import get_user_model
from django.core.exceptions import PermissionDenied
from django.db import IntegrityError, transaction
from django.db.models import Q
from django.utils.text import slugify

from ujiweb.access import policy
from ujiweb.audit import services as audit
from ujiweb.labs.models import Lab, Membership, Role


class LastManagerError(ValueError):
    """A lab must keep at least one manager."""


class InviteError(ValueError):
    """The person to add cannot be found, or is a member already; the message says which."""


class LabNameTaken(ValueError):
    """Lab names and slugs are unique in the database."""


def create_lab(*, name: str, slug: str | None = None, creator=None) -> Lab:
    """Create a lab; ``creator`` (when given) becomes its manager. No access check: for
    administrators (the admin, commands); users go through :func:`open_lab`."""
    name = name.strip()
    slug = slug or slugify(name)[:64] or "lab"
    if Lab.objects.filter(Q(name__iexact=name) | Q(slug=slug)).exists():
        raise LabNameTaken(f"A lab named {name!r} (or with the short name {slug!r}) exists.")
    try:
        with transaction.atomic():
            lab = Lab.objects.create(name=name, slug=slug)
            if creator is not None:
                Membership.objects.create(lab=lab, user=creator, role=Role.MANAGER)
    except IntegrityError:  # created by someone else in the meantime
        raise LabNameTaken(f"A lab named {name!r} exists.") from None
    return lab


def open_lab(*, user, name: str, slug: str | None = None) -> Lab:
    """A lab created by ``user`` (who must be allowed to), with ``user`` as its manager."""
    if not policy.may_create_lab(user):
        raise PermissionDenied(
            "Labs are created by the administrators; ask them to create yours and make you "
            "its manager."
        )
    if not name.strip():
        raise LabNameTaken("Give the lab a name.")
    return create_lab(name=name, slug=slug, creator=user)


def rename_lab(*, user, lab: Lab, name: str) -> Lab:
    """Change the name of ``lab`` (its managers)."""
    policy.require(user, policy.Action.MANAGE, lab)
    name = name.strip()
    if not name:
        raise LabNameTaken("Give the lab a name.")
    if Lab.objects.filter(name__iexact=name).exclude(pk=lab.pk).exists():
        raise LabNameTaken(f"A lab named {name!r} exists.")
    try:
        with transaction.atomic():
            lab.name = name
            lab.save(update_fields=["name"])
    except IntegrityError:
        raise LabNameTaken(f"A lab named {name!r} exists.") from None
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
        if created:
            _audit(by, lab, "member_added", user, {"role": role})
        elif membership.role != role:
            _check_keeps_a_manager(lab, membership, new_role=role)
            _audit(by, lab, "member_role_changed", user, {"from": membership.role, "to": role})
            membership.role = role
            membership.save(update_fields=["role"])
    return membership


def invite_member(*, lab: Lab, who: str, role: str = Role.VIEWER, by) -> Membership:
    """Add the existing user whose username or email is ``who`` to ``lab``.

    Raises InviteError when no account (or more than one, for an email) matches, or when the
    user is a member already (change their role instead).
    """
    policy.require(by, policy.Action.MANAGE, lab)
    who = who.strip()
    if not who:
        raise InviteError("Give the username or the email address of the person to add.")
    users = get_user_model().objects.filter(is_active=True)
    found = list(users.filter(Q(username__iexact=who) | Q(email__iexact=who))[:2])
    exact = [u for u in found if u.get_username().lower() == who.lower()]
    if exact:
        found = exact[:1]
    if not found:
        raise InviteError(
            f"No account has the username or email {who!r}. People need an account before "
            "they can be added; ask an administrator to create one."
        )
    if len(found) > 1:
        raise InviteError(
            f"Several accounts use the email {who!r}; add the person by username instead."
        )
    user = found[0]
    existing = Membership.objects.filter(lab=lab, user=user).first()
    if existing is not None:
        raise InviteError(
            f"{user.get_username()} is already a {existing.role} of {lab.name}; change "
            "their role in the list instead."
        )
    return add_member(lab=lab, user=user, role=role, by=by)


def remove_member(*, lab: Lab, user, by=None) -> None:
    if by is not None:
        policy.require(by, policy.Action.MANAGE, lab)
    with transaction.atomic():
        membership = Membership.objects.select_for_update().filter(lab=lab, user=user).first()
        if membership is None:
            return
        _check_keeps_a_manager(lab, membership, new_role=None)
        _audit(by, lab, "member_removed", user, {"role": membership.role})
        membership.delete()


def _audit(by, lab: Lab, action: str, member, details: dict) -> None:
    # Changes made by administrative commands (by=None: the demo, the shell, the tests'
    # factories) are not a manager's doing; the admin keeps its own history.
    if by is None:
        return
    audit.record(
        actor=by,
        lab=lab,
        action=action,
        object_type="membership",
        object_label=member.get_username(),
        details=details,
    )


def _check_keeps_a_manager(lab: Lab, membership: Membership, *, new_role: str | None) -> None:
    if membership.role != Role.MANAGER or new_role == Role.MANAGER:
        return
    # Lock the managers' rows so two concurrent demotions cannot both pass this check.
    managers = list(
        Membership.objects.select_for_update().filter(lab=lab, role=Role.MANAGER).values("pk")
    )
    if len(managers) <= 1:
        raise LastManagerError(f"{lab.name} must keep at least one manager.")
