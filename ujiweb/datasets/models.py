"""Datasets: a lab's citable, licensed cohort, frozen into numbered versions.

A :class:`Dataset` holds what is cited (title, authors, licence...) and the cohort query it
is made from (the query string of the cohort exports). Freezing resolves the query to its
trial results and makes a :class:`DatasetVersion`; each :class:`VersionPin` names one trial
and the run whose result the version holds, so nothing uploaded or re-run later changes it.
The version also keeps what the dataset cited when it was frozen (``metadata``): the
managers' later edits of the dataset show on the dataset's page and in later versions, never
in a frozen version's files or landing page.

A session deleted later (consent withdrawn) leaves its pins with no result and no session,
dated: the version's files are rebuilt without it and say how many sessions were withdrawn
on which date. Who reads a version is decided by the access policy from its pins'
sessions (``EVERY_SESSION_LOOKUP``): those who read every one of them.
"""

from __future__ import annotations

import dataclasses
import uuid

from django.conf import settings
from django.db import models

from ujiweb.labs.models import Lab
from ujiweb.processing.models import TrialResult
from ujiweb.studies.models import Session, Trial


class Licence(models.TextChoices):
    """The licences a dataset may carry (SPDX identifiers)."""

    CC_BY_4_0 = "CC-BY-4.0", "Creative Commons Attribution 4.0"
    CC_BY_SA_4_0 = "CC-BY-SA-4.0", "Creative Commons Attribution-ShareAlike 4.0"
    CC_BY_NC_4_0 = "CC-BY-NC-4.0", "Creative Commons Attribution-NonCommercial 4.0"
    CC0_1_0 = "CC0-1.0", "Creative Commons Zero 1.0 (public domain dedication)"
    ODC_BY_1_0 = "ODC-By-1.0", "Open Data Commons Attribution 1.0"
    PDDL_1_0 = "PDDL-1.0", "Open Data Commons Public Domain Dedication and Licence 1.0"


LICENCE_URLS = {
    Licence.CC_BY_4_0: "https://creativecommons.org/licenses/by/4.0/",
    Licence.CC_BY_SA_4_0: "https://creativecommons.org/licenses/by-sa/4.0/",
    Licence.CC_BY_NC_4_0: "https://creativecommons.org/licenses/by-nc/4.0/",
    Licence.CC0_1_0: "https://creativecommons.org/publicdomain/zero/1.0/",
    Licence.ODC_BY_1_0: "https://opendatacommons.org/licenses/by/1-0/",
    Licence.PDDL_1_0: "https://opendatacommons.org/licenses/pddl/1-0/",
}


class BuildStatus(models.TextChoices):
    NONE = "none", "Not built"
    QUEUED = "queued", "Queued"
    RUNNING = "running", "Building"
    READY = "ready", "Ready"
    FAILED = "failed", "Failed"


@dataclasses.dataclass(frozen=True)
class Cited:
    """What a dataset cites: its current fields (:attr:`Dataset.cited`), which its managers
    may edit, or a version's as they were when it was frozen (:attr:`DatasetVersion.cited`),
    which never change. Every citation file and landing page is made from one of these."""

    title: str
    description: str
    authors: list  # [{"name", "affiliation", "orcid"}]
    licence: str
    how_to_cite: str
    funding: str
    ethics: str
    keywords: list
    doi: str


#: The fields of :class:`Cited`: the dataset's editable fields, snapshotted by each version.
CITED = tuple(f.name for f in dataclasses.fields(Cited))


class Dataset(models.Model):
    LAB_LOOKUP = "lab"
    # Read by the members of its lab, and by whoever reads one of its versions.
    READ_THROUGH = "versions"

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    lab = models.ForeignKey(Lab, on_delete=models.CASCADE, related_name="datasets")
    title = models.CharField(max_length=300)
    description = models.TextField()
    # [{"name", "affiliation", "orcid"}], in order of authorship; ORCID bare (0000-0002-...).
    authors = models.JSONField(default=list)
    licence = models.CharField(max_length=16, choices=Licence.choices)
    how_to_cite = models.TextField(blank=True)
    funding = models.TextField(blank=True)
    ethics = models.TextField(blank=True, help_text="Ethics statement or approvals.")
    keywords = models.JSONField(default=list, blank=True)
    doi = models.CharField(max_length=200, blank=True, help_text="Minted elsewhere: 10.xxxx/...")
    # The cohort query, as the query string of the cohort exports (filters only).
    query = models.TextField(blank=True)
    created_at = models.DateTimeField(auto_now_add=True)
    created_by = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )

    class Meta:
        ordering = ["title", "pk"]
        constraints = [
            models.CheckConstraint(
                condition=models.Q(licence__in=Licence.values), name="dataset_licence_valid"
            ),
        ]

    def __str__(self) -> str:
        return self.title

    @property
    def cited(self) -> Cited:
        return Cited(**{name: getattr(self, name) for name in CITED})


class DatasetVersion(models.Model):
    LAB_LOOKUP = "dataset__lab"
    # Read by exactly those who read every session pinned in it (ujiweb.access.policy).
    EVERY_SESSION_LOOKUP = "pins__session"

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    dataset = models.ForeignKey(Dataset, on_delete=models.CASCADE, related_name="versions")
    number = models.PositiveIntegerField()
    query = models.TextField(blank=True, help_text="The dataset's query when it was frozen.")
    # The dataset's cited fields (CITED) when it was frozen: its files and page use these.
    metadata = models.JSONField(default=dict)
    frozen_at = models.DateTimeField()
    frozen_by = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    code_version = models.CharField(max_length=100, blank=True)
    # The files: built by a worker (claimed like a run: a token guards the writes, a lease
    # renewed by the worker, the sweep publishing again what no worker will take).
    build_status = models.CharField(
        max_length=16, choices=BuildStatus.choices, default=BuildStatus.NONE
    )
    build_progress = models.FloatField(default=0.0, help_text="0 to 1.")
    build_stage = models.CharField(max_length=200, blank=True)
    build_error = models.TextField(blank=True)
    build_token = models.UUIDField(null=True, blank=True)
    build_heartbeat_at = models.DateTimeField(null=True, blank=True)
    build_queued_at = models.DateTimeField(null=True, blank=True)
    # When the broker last took the build's task (empty: never, or the publish failed).
    build_published_at = models.DateTimeField(null=True, blank=True)
    # Builds taken over from a worker that stopped renewing its lease (killed, out of memory).
    build_lost_workers = models.PositiveIntegerField(default=0)
    built_at = models.DateTimeField(null=True, blank=True)
    # Bumped by each withdrawal: a build of an older generation does not overwrite a newer one.
    generation = models.PositiveIntegerField(default=0)

    class Meta:
        ordering = ["dataset", "number"]
        constraints = [
            models.UniqueConstraint(fields=["dataset", "number"], name="version_number_unique"),
            models.CheckConstraint(
                condition=models.Q(build_status__in=BuildStatus.values),
                name="version_build_status_valid",
            ),
        ]

    def __str__(self) -> str:
        return f"{self.metadata.get('title') or self.dataset.title}, version {self.number}"

    @property
    def cited(self) -> Cited:
        return Cited(**{name: self.metadata[name] for name in CITED})


class VersionPin(models.Model):
    """One trial of a version and the run it was taken from. The ids are copied so that the
    pin still says what it was after a withdrawal emptied its keys."""

    LAB_LOOKUP = "version__dataset__lab"

    version = models.ForeignKey(DatasetVersion, on_delete=models.CASCADE, related_name="pins")
    result = models.ForeignKey(
        TrialResult, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    trial = models.ForeignKey(
        Trial, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    session = models.ForeignKey(
        Session, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    lab = models.ForeignKey(Lab, null=True, blank=True, on_delete=models.SET_NULL, related_name="+")
    trial_public_id = models.UUIDField()
    run_public_id = models.UUIDField()
    session_public_id = models.UUIDField()
    lab_name = models.CharField(max_length=200, help_text="The contributing lab, as credited.")
    withdrawn_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["version", "pk"]
        constraints = [
            models.UniqueConstraint(fields=["version", "trial_public_id"], name="pin_trial_once"),
        ]


class VersionFile(models.Model):
    """One file of a version's current build (``path`` as in ``manifest.tsv``)."""

    LAB_LOOKUP = "version__dataset__lab"

    version = models.ForeignKey(DatasetVersion, on_delete=models.CASCADE, related_name="files")
    path = models.CharField(max_length=300)
    file = models.FileField(max_length=500)
    size = models.BigIntegerField()
    sha256 = models.CharField(max_length=64)
    content_type = models.CharField(max_length=100, default="application/octet-stream")

    class Meta:
        ordering = ["version", "path"]
        constraints = [
            models.UniqueConstraint(fields=["version", "path"], name="version_file_path_unique"),
        ]
