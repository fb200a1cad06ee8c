"""A lab's members (managers invite by username or email, change roles, remove) and its
audit log."""

from __future__ import annotations

from django.contrib import messages
from django.contrib.auth.decorators import login_required
from django.http import Http404
from django.shortcuts import redirect, render
from django.views.decorators.http import require_GET, require_POST

from ujiweb.access.policy import ROLES_ALLOWED, Action
from ujiweb.audit import selectors as audit
from ujiweb.labs import selectors as labs
from ujiweb.labs import services
from ujiweb.web.manage_forms import InviteForm, RemoveForm, RoleForm

#: The activity page shows this many of the newest events.
EVENTS_SHOWN = 300


def _members_page(request, lab, invite=None, status=200):
    role = labs.role_in(request.user, lab)
    return render(
        request,
        "web/lab_members.html",
        {
            "lab": lab,
            "members": labs.members_of(request.user, lab),
            "can_manage": role in ROLES_ALLOWED[Action.MANAGE],
            "invite": invite or InviteForm(),
            "roles": RoleForm.base_fields["role"].choices,
        },
        status=status,
    )


@require_GET
@login_required
def lab_members(request, lab_id):
    return _members_page(request, labs.lab_by_id(request.user, lab_id))


@require_POST
@login_required
def lab_invite(request, lab_id):
    lab = labs.lab_by_id(request.user, lab_id, Action.MANAGE)
    form = InviteForm(request.POST)
    if form.is_valid():
        try:
            membership = services.invite_member(
                lab=lab,
                who=form.cleaned_data["who"],
                role=form.cleaned_data["role"],
                by=request.user,
            )
        except services.InviteError as refused:
            form.add_error("who", str(refused))
        else:
            messages.success(
                request,
                f"{membership.user.get_username()} is now a {membership.role} of {lab.name}.",
            )
            return redirect("web:lab-members", lab_id=lab.public_id)
    return _members_page(request, lab, invite=form, status=422)


@require_POST
@login_required
def lab_member_role(request, lab_id):
    lab = labs.lab_by_id(request.user, lab_id, Action.MANAGE)
    form = RoleForm(request.POST)
    if not form.is_valid():
        messages.error(request, "Choose one of the roles.")
        return redirect("web:lab-members", lab_id=lab.public_id)
    member = labs.member_named(request.user, lab, form.cleaned_data["username"])
    try:
        services.add_member(lab=lab, user=member, role=form.cleaned_data["role"], by=request.user)
    except services.LastManagerError as refused:
        messages.error(request, str(refused))
    else:
        messages.success(request, f"{member.get_username()} is now a {form.cleaned_data['role']}.")
    return redirect("web:lab-members", lab_id=lab.public_id)


@require_POST
@login_required
def lab_member_remove(request, lab_id):
    lab = labs.lab_by_id(request.user, lab_id, Action.MANAGE)
    form = RemoveForm(request.POST)
    if not form.is_valid():
        raise Http404("No member named.")
    member = labs.member_named(request.user, lab, form.cleaned_data["username"])
    try:
        services.remove_member(lab=lab, user=member, by=request.user)
    except services.LastManagerError as refused:
        messages.error(request, str(refused))
    else:
        messages.success(request, f"{member.get_username()} is no longer a member of {lab.name}.")
    if member == request.user:
        return redirect("web:dashboard")
    return redirect("web:lab-members", lab_id=lab.public_id)


@require_GET
@login_required
def lab_activity(request, lab_id):
    lab = labs.lab_by_id(request.user, lab_id, Action.MANAGE)
    events = list(audit.events_of(request.user, lab)[:EVENTS_SHOWN])
    return render(request, "web/lab_activity.html", {"lab": lab, "events": events})
