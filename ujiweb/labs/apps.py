from django.apps import AppConfig


class LabsConfig(AppConfig):
    name = "ujiweb.labs"
    label = "labs"
    verbose_name = "Labs and memberships"
