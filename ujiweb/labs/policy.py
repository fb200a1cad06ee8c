"""The one place that decides whether a user may do something to an object.

Every selector and service scopes its querysets or checks its object through this module, so
the rules live here and nowhere else. Today the rule is lab membership: a user sees what the
labs they belong to own, contributes to labs where they are contributor or manager, and
manages labs where they are manager. Sharing between labs (visibility, embargo) extends
:func:`scope` and :func:`allows`; callers do not change.

Each model names the path from itself to its owning lab in a ``LAB_LOOKUP`` class attribute
(``""`` for :class:`~ujiweb.labs.models.Lab` itself, ``"subject__lab"`` for a session...), so
this module needs no import of the other apps.

An object of a lab the user cannot see is reported as missing (404), never as forbidden: its
existence is itself data. An object the user sees but may not change is forbidden (403).
"""

from __future__ import annotations

import enum
from typing import TypeVar

from django.core.exceptions import PermissionDenied, ValidationError
from django.db import models
from django.http import Http404

from ujiweb.labs.models import Lab, Membership, Role

M = TypeVar("M", bound=models.Model)


class Action(enum.StrEnum):
    VIEW = "view"  # read pages, download files
    CONTRIBUTE = "contribute"  # upload sessions, add subjects, reprocess, replace files
    MANAGE = "manage"  # manage members, delete data


ROLES_ALLOWED: dict[Action, tuple[str, ...]] = {
    Action.VIEW: (Role.VIEWER, Role.CONTRIBUTOR, Role.MANAGER),
    Action.CONTRIBUTE: (Role.CONTRIBUTOR, Role.MANAGER),
    Action.MANAGE: (Role.MANAGER,),
}


def _lab_lookup(model: type[models.Model]) -> str:
    try:
        return model.LAB_LOOKUP  # type: ignore[attr-defined]
    except AttributeError:
        raise TypeError(
            f"{model.__name__} declares no LAB_LOOKUP; the policy cannot scope it"
        ) from None


def lab_ids(user, action: Action = Action.VIEW) -> models.QuerySet:
    """Ids of the labs where ``user`` may do ``action``, as a subquery."""
    if user is None or not user.is_authenticated or not user.is_active:
        return Membership.objects.none().values("lab_id")
    return Membership.objects.filter(user=user, role__in=ROLES_ALLOWED[action]).values("lab_id")


def labs(user, action: Action = Action.VIEW) -> models.QuerySet[Lab]:
    """The labs where ``user`` may do ``action``."""
    return Lab.objects.filter(pk__in=lab_ids(user, action))


def scope(user, action: Action, queryset: models.QuerySet[M]) -> models.QuerySet[M]:
    """``queryset`` narrowed to the objects ``user`` may do ``action`` to."""
    lookup = _lab_lookup(queryset.model)
    field = f"{lookup}__in" if lookup else "pk__in"
    return queryset.filter(**{field: lab_ids(user, action)})


def allows(user, action: Action, obj: models.Model) -> bool:
    """Whether ``user`` may do ``action`` to ``obj`` (one query)."""
    if obj.pk is None:
        return False
    return scope(user, action, type(obj)._default_manager.filter(pk=obj.pk)).exists()


def role_in(user, lab: Lab) -> str | None:
    """The user's role in ``lab``, or None when not a member."""
    if user is None or not user.is_authenticated:
        return None
    return Membership.objects.filter(user=user, lab=lab).values_list("role", flat=True).first()


def get_or_404(user, action: Action, queryset: models.QuerySet[M], **lookup) -> M:
    """The one object of ``queryset`` matching ``lookup`` that ``user`` may ``action``.

    Raises Http404 when it does not exist or belongs to a lab the user cannot see, and
    PermissionDenied when the user sees it but may not do ``action`` to it.
    """
    try:
        obj = scope(user, Action.VIEW, queryset).get(**lookup)
    except (queryset.model.DoesNotExist, ValidationError, ValueError, TypeError):
        # A malformed id (not a UUID) is just another missing object.
        raise Http404(f"No {queryset.model._meta.verbose_name} matches the given query.") from None
    if action is not Action.VIEW:
        require(user, action, obj)
    return obj


def require(user, action: Action, obj: models.Model) -> None:
    """Raise unless ``user`` may do ``action`` to ``obj`` (404 when unseen, 403 otherwise)."""
    if allows(user, action, obj):
        return
    if action is not Action.VIEW and allows(user, Action.VIEW, obj):
        raise PermissionDenied(f"Your role in this lab does not allow you to {action} here.")
    raise Http404(f"No {type(obj)._meta.verbose_name} matches the given query.")
