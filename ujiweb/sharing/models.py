"""Who besides its own lab may read a session: visibility, consortia and embargoes.

Every session has a *visibility*. ``private`` (the default): only the members of the lab that
owns it. ``labs``: also every member of the labs it is shared with. ``consortium``: also every
member of the labs of one named consortium. ``public``: every signed-in user of the database.

A private or lab-shared session may carry an *embargo*: from the embargo date on (the day
itself included, in the server's time zone) it is read as if its visibility were
``release_to`` (the consortium or the public), with nothing to do on that day. The fields live
on :class:`ujiweb.studies.models.Session`; what they allow is decided in
:mod:`ujiweb.labs.policy` only. Sharing only ever grants reading: uploading, reprocessing,
sharing and deleting stay with the owning lab's roles.
"""

from __future__ import annotations

import uuid

from django.db import models

from ujiweb.labs.models import Lab


class Visibility(models.TextChoices):
    PRIVATE = "private", "Private to its lab"
    LABS = "labs", "Shared with chosen labs"
    CONSORTIUM = "consortium", "Shared with a consortium"
    PUBLIC = "public", "Public (every signed-in user)"


class Release(models.TextChoices):
    """What an embargoed session becomes on its embargo date."""

    CONSORTIUM = "consortium", "The consortium"
    PUBLIC = "public", "The public"


class Consortium(models.Model):
    """A named group of labs a session can be shared with in one choice (created in the admin)."""

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    name = models.CharField(max_length=200, unique=True)
    slug = models.SlugField(max_length=64, unique=True)
    labs = models.ManyToManyField(Lab, related_name="consortia", blank=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["name"]
        verbose_name_plural = "consortia"

    def __str__(self) -> str:
        return self.name
