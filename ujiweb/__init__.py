"""The web application around the kinematics core: labs upload sessions, workers compute them.

The Celery app is imported here so that ``@shared_task`` functions bind to it whenever Django
starts (web process or worker).
"""

from ujiweb.celery import app as celery_app

__all__ = ["celery_app"]
