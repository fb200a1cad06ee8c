from django.apps import AppConfig


class WebConfig(AppConfig):
    name = "ujiweb.web"
    label = "web"
    verbose_name = "Pages"
