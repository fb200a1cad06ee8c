from django.contrib import admin

from ujiweb.audit.models import AuditEvent


@admin.register(AuditEvent)
class AuditEventAdmin(admin.ModelAdmin):
    """Read only: an audit log that administrators could edit would prove nothing."""

    list_display = ["at", "actor_name", "lab", "action", "object_type", "object_label", "via"]
    list_filter = ["action", "lab", "via"]
    search_fields = ["actor_name", "object_label", "object_id"]
    readonly_fields = [f.name for f in AuditEvent._meta.fields]

    def has_add_permission(self, request):
        return False

    def has_change_permission(self, request, obj=None):
        return False

    def has_delete_permission(self, request, obj=None):
        return False
