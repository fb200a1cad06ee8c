"""Labs, who belongs to them, and the consortia they form.

Every piece of data is owned by exactly one lab. A consortium is a named group of labs that
a session can be shared with in one choice (see ``studies.models.Visibility``).
"""

from __future__ import annotations

import uuid

from django.conf import settings
from django.db import models


class Role(models.TextChoices):
    VIEWER = "viewer", "Viewer"  # sees the lab's data
    CONTRIBUTOR = "contributor", "Contributor"  # also uploads and reprocesses
    MANAGER = "manager", "Manager"  # also manages members and deletes


class Lab(models.Model):
    # Scoping path from this model to its owning lab, read by ujiweb.access.policy.
    LAB_LOOKUP = ""

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    name = models.CharField(max_length=200, unique=True)
    slug = models.SlugField(max_length=64, unique=True)
    created_at = models.DateTimeField(auto_now_add=True)
    members = models.ManyToManyField(
        settings.AUTH_USER_MODEL, through="Membership", related_name="labs"
    )

    class Meta:
        ordering = ["name"]

    def __str__(self) -> str:
        return self.name


class Membership(models.Model):
    LAB_LOOKUP = "lab"

    lab = models.ForeignKey(Lab, on_delete=models.CASCADE, related_name="memberships")
    user = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="memberships"
    )
    role = models.CharField(max_length=16, choices=Role.choices, default=Role.VIEWER)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["lab", "user"], name="membership_one_per_user_lab"),
            models.CheckConstraint(
                condition=models.Q(role__in=Role.values), name="membership_role_valid"
            ),
        ]

    def __str__(self) -> str:
        return f"{self.user} in {self.lab} ({self.role})"


class Consortium(models.Model):
    """A named group of labs a session can be shared with in one choice (created in the admin)."""

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    name = models.CharField(max_length=200, unique=True)
    slug = models.SlugField(max_length=64, unique=True)
    labs = models.ManyToManyField(Lab, related_name="consortia", blank=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        # Created by the sharing app before it moved here; the table keeps its name.
        db_table = "sharing_consortium"
        ordering = ["name"]
        verbose_name_plural = "consortia"

    def __str__(self) -> str:
        return self.name
