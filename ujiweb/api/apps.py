from django.apps import AppConfig


class ApiConfig(AppConfig):
    name = "ujiweb.api"
    label = "api"
    verbose_name = "REST API and personal tokens"
