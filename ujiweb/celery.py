"""The Celery application. Every setting lives in ``ujiweb.settings`` under ``CELERY_*``."""

import logging
import os

from celery import Celery
from celery.signals import worker_init

logger = logging.getLogger(__name__)

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "ujiweb.settings")

app = Celery("ujiweb")
# https://docs.celeryq.dev/en/stable/django/first-steps-with-django.html
app.config_from_object("django.conf:settings", namespace="CELERY")
app.autodiscover_tasks()


@worker_init.connect
def _compile_kernels(**_kwargs):
    """Compile the kinematics kernels once in the main worker process, before it forks.

    Otherwise the first task of every pool process would pay the compilation (seconds after
    an install) or the loading from the cache.
    """
    from kinematics.warmup import compile_kernels

    logger.info("kinematics kernels ready in %.1f s", compile_kernels())
