"""Dataset pages: the datasets a user reads, a new dataset and the edit of one (managers), a
dataset with its versions, and each version's landing page (citation, counts, plots, files)."""

from __future__ import annotations

from django.contrib import messages
from django.contrib.auth.decorators import login_required
from django.http import JsonResponse
from django.shortcuts import redirect, render
from django.views.decorators.http import require_GET, require_http_methods, require_POST

from ujiweb.access import policy
from ujiweb.access.policy import Action
from ujiweb.datasets import downloads, files, selectors, services
from ujiweb.datasets.formats import citation_text
from ujiweb.labs import selectors as labs
from ujiweb.problems import Refused
from ujiweb.web.dataset_forms import CitedForm, DatasetForm
from ujiweb.web.views.explore import plot_context


@require_GET
@login_required
def dataset_list(request):
    return render(
        request,
        "web/datasets.html",
        {
            "datasets": selectors.readable_datasets(request.user),
            "may_create": policy.labs(request.user, Action.PUBLISH).exists(),
        },
    )


@require_http_methods(["GET", "POST"])
@login_required
def dataset_new(request):
    mine = list(policy.labs(request.user, Action.PUBLISH).order_by("name"))
    if not mine:
        return render(request, "403.html", status=403)
    form = DatasetForm(
        request.POST or None, labs=mine, initial={"query": request.GET.get("query", "")}
    )
    if request.method == "POST" and form.is_valid():
        lab = labs.lab_by_id(request.user, form.cleaned_data["lab"], Action.PUBLISH)
        try:
            dataset = services.create_dataset(
                user=request.user, lab=lab, data=form.service_data(), via="web"
            )
        except Refused as refused:
            for p in refused.problems:
                field = p.field.split(".")[0]
                form.add_error(field if field in form.fields else None, p.message)
        else:
            return redirect("web:dataset", dataset.public_id)
    status = 400 if form.errors else 200
    return render(request, "web/dataset_new.html", {"form": form}, status=status)


@require_GET
@login_required
def dataset_detail(request, dataset_id):
    dataset = selectors.dataset_by_id(request.user, dataset_id)
    return render(
        request,
        "web/dataset.html",
        {
            "dataset": dataset,
            "versions": selectors.versions_of_dataset(request.user, dataset),
            "may_freeze": policy.allows(request.user, Action.PUBLISH, dataset),
        },
    )


@require_http_methods(["GET", "POST"])
@login_required
def dataset_edit(request, dataset_id):
    """What the dataset cites, edited by its lab's managers; frozen versions keep theirs."""
    dataset = selectors.dataset_by_id(request.user, dataset_id, Action.PUBLISH)
    form = CitedForm(request.POST or None, initial=CitedForm.initial_of(dataset.cited))
    if request.method == "POST" and form.is_valid():
        try:
            services.update_dataset(
                user=request.user, dataset=dataset, data=form.service_data(), via="web"
            )
        except Refused as refused:
            for p in refused.problems:
                field = p.field.split(".")[0]
                form.add_error(field if field in form.fields else None, p.message)
        else:
            messages.success(request, "Saved. Versions frozen before keep what they cited.")
            return redirect("web:dataset", dataset.public_id)
    status = 400 if form.errors else 200
    context = {"form": form, "dataset": dataset}
    return render(request, "web/dataset_edit.html", context, status=status)


@require_POST
@login_required
def dataset_freeze(request, dataset_id):
    dataset = selectors.dataset_by_id(request.user, dataset_id, Action.PUBLISH)
    try:
        version = services.freeze(user=request.user, dataset=dataset, via="web")
    except Refused as refused:
        messages.error(request, "; ".join(p.message for p in refused.problems))
        return redirect("web:dataset", dataset.public_id)
    return redirect("web:dataset-version", dataset.public_id, version.number)


def _version(request, dataset_id, number):
    dataset = selectors.dataset_by_id(request.user, dataset_id)
    return selectors.version_of_dataset(request.user, dataset, number)


@require_GET
@login_required
def version_detail(request, dataset_id, number):
    version = _version(request, dataset_id, number)
    dataset = version.dataset
    facts = selectors.facts_of(version)
    stored = {f.path: f for f in selectors.files_of_version(request.user, version)}
    previous = selectors.versions_of_dataset(request.user, dataset).filter(number__lt=number)
    previous = previous.order_by("-number").first()
    return render(
        request,
        "web/dataset_version.html",
        {
            "dataset": dataset,
            "version": version,
            # What the version cited when it was frozen, not the dataset's later edits.
            "cited": version.cited,
            "citation": citation_text(version.cited, facts),
            "facts": facts,
            "counts": selectors.counts_of(version),
            "withdrawal": selectors.withdrawal_of(version),
            "files": [(path, files.describe(path), stored[path]) for path in sorted(stored)],
            "build": selectors.build_progress(request.user, version),
            "previous": previous,
            "diff": selectors.diff(previous, version) if previous else None,
            **plot_context(request.GET),
        },
    )


@require_POST
@login_required
def version_build(request, dataset_id, number):
    version = _version(request, dataset_id, number)
    services.request_build(user=request.user, version=version)
    return redirect("web:dataset-version", version.dataset.public_id, version.number)


@require_GET
@login_required
def version_status(request, dataset_id, number):
    return JsonResponse(
        selectors.build_progress(request.user, _version(request, dataset_id, number))
    )


@require_GET
@login_required
def version_file(request, dataset_id, number, path):
    version = _version(request, dataset_id, number)
    return downloads.file_download(request.user, version, path, via="web")
