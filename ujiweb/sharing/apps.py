from django.apps import AppConfig


class SharingConfig(AppConfig):
    name = "ujiweb.sharing"
    label = "sharing"
    verbose_name = "Sharing between labs"
