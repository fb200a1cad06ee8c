from django.contrib import admin

from ujiweb.sharing.models import Consortium


@admin.register(Consortium)
class ConsortiumAdmin(admin.ModelAdmin):
    list_display = ["name", "slug", "created_at"]
    search_fields = ["name", "slug"]
    prepopulated_fields = {"slug": ["name"]}
    filter_horizontal = ["labs"]
    readonly_fields = ["public_id", "created_at"]
