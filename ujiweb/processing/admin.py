from django.contrib import admin

from ujiweb.processing.models import AngleSummary, ProcessingRun, TrialResult


class TrialResultInline(admin.TabularInline):
    model = TrialResult
    extra = 0
    fields = ["trial", "name", "n_frames", "rate_hz"]
    readonly_fields = fields
    can_delete = False
    show_change_link = True


@admin.register(ProcessingRun)
class ProcessingRunAdmin(admin.ModelAdmin):
    list_display = ["public_id", "session", "status", "progress", "attempts", "created_at"]
    list_filter = ["status"]
    search_fields = ["public_id", "session__subject__code"]
    readonly_fields = [f.name for f in ProcessingRun._meta.fields]
    inlines = [TrialResultInline]


class AngleSummaryInline(admin.TabularInline):
    model = AngleSummary
    extra = 0
    readonly_fields = [
        "angle",
        "group",
        "minimum",
        "maximum",
        "mean",
        "range_of_motion",
        "value_at_event",
        "n_valid",
        "n_filled",
    ]
    fields = readonly_fields
    can_delete = False


@admin.register(TrialResult)
class TrialResultAdmin(admin.ModelAdmin):
    list_display = ["name", "run", "trial", "n_frames"]
    raw_id_fields = ["run", "trial", "angles", "angles_csv", "mot", "trc"]
    inlines = [AngleSummaryInline]
