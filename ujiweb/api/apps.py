from django.apps import AppConfig


class ApiConfig(AppConfig):
    name = "ujiweb.api"
    label = "api"
    verbose_name = "REST API and personal tokens"

    def ready(self):
        # Registers the token scheme with drf-spectacular.
        from ujiweb.api import authentication  # noqa: F401
