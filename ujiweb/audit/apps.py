from django.apps import AppConfig


class AuditConfig(AppConfig):
    name = "ujiweb.audit"
    label = "audit"
    verbose_name = "Audit log"
