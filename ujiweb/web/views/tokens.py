"""Personal API tokens: create one (shown once, on the page that answers the form) or revoke."""

from __future__ import annotations

from django.contrib import messages
from django.contrib.auth.decorators import login_required
from django.shortcuts import redirect, render
from django.views.decorators.cache import never_cache
from django.views.decorators.http import require_http_methods, require_POST

from ujiweb.api import selectors, services
from ujiweb.web.manage_forms import TokenForm


@never_cache  # the answer to the form holds the new token: no cache may keep it
@require_http_methods(["GET", "POST"])
@login_required
def tokens(request):
    form = TokenForm(request.POST or None)
    new_key = None
    status = 200
    if request.method == "POST":
        if form.is_valid():
            try:
                _, new_key = services.create_token(
                    user=request.user, name=form.cleaned_data["name"]
                )
            except services.TokenNameError as refused:
                form.add_error("name", str(refused))
            else:
                form = TokenForm()
        if new_key is None:
            status = 422
    return render(
        request,
        "web/tokens.html",
        {"tokens": selectors.tokens_of(request.user), "form": form, "new_key": new_key},
        status=status,
    )


@require_POST
@login_required
def token_revoke(request, token_id):
    token = services.revoke_token(user=request.user, public_id=token_id)
    messages.success(request, f"The token “{token.name}” is revoked; scripts using it now get 401.")
    return redirect("web:tokens")
