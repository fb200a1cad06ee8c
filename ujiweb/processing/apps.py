from django.apps import AppConfig


class ProcessingConfig(AppConfig):
    name = "ujiweb.processing"
    label = "processing"
    verbose_name = "Processing runs and results"
