from django.apps import AppConfig


class StudiesConfig(AppConfig):
    name = "ujiweb.studies"
    label = "studies"
    verbose_name = "Subjects, sessions and trials"
