from django.apps import AppConfig


class EventsConfig(AppConfig):
    name = "ujiweb.events"
    default_auto_field = "django.db.models.BigAutoField"

    def ready(self) -> None:
        from ujiweb.events import signals  # noqa: F401  (connects the receivers)
