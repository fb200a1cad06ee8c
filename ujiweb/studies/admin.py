from django.contrib import admin

from ujiweb.studies.models import Session, StoredFile, Subject, Trial


@admin.register(Subject)
class SubjectAdmin(admin.ModelAdmin):
    list_display = ["code", "lab", "sex", "handedness", "created_at"]
    list_filter = ["lab", "sex", "handedness"]
    search_fields = ["code"]
    readonly_fields = ["public_id", "created_at"]


class TrialInline(admin.TabularInline):
    model = Trial
    extra = 0
    fields = ["position", "label", "grasp_type", "object_name", "repetition", "file"]
    raw_id_fields = ["file"]


@admin.register(Session)
class SessionAdmin(admin.ModelAdmin):
    list_display = ["subject", "date", "side", "protocol", "visibility", "created_at"]
    list_filter = ["subject__lab", "side", "visibility"]
    search_fields = ["subject__code", "protocol"]
    raw_id_fields = ["ref1", "ref2", "subject"]
    # Visibility changes go through the sharing service (the lab's managers), which writes
    # the audit log; the admin shows them only.
    readonly_fields = [
        "public_id",
        "created_at",
        "visibility",
        "shared_with",
        "consortium",
        "embargo_until",
        "release_to",
    ]
    inlines = [TrialInline]


@admin.register(StoredFile)
class StoredFileAdmin(admin.ModelAdmin):
    list_display = ["original_name", "kind", "lab", "size", "sha256", "created_at"]
    list_filter = ["kind", "lab"]
    search_fields = ["original_name", "sha256"]
    raw_id_fields = ["session"]
    readonly_fields = ["public_id", "created_at", "sha256", "size"]
