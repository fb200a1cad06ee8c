"""The Celery application. Every setting lives in ``ujiweb.settings`` under ``CELERY_*``."""

import logging
import os

from celery import Celery
from celery.signals import worker_init, worker_ready, worker_shutdown

from ujiweb.processing import scratch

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


_sweeper = None


@worker_init.connect
def _own_temporary_folder(**_kwargs):
    """Remove what killed workers left, then give this worker (and its pool, forked later) a
    temporary folder of its own; see ``ujiweb.processing.scratch``."""
    scratch.enter_worker_folder()


@worker_ready.connect
def _start_sweeping(**_kwargs):
    """Publish again, periodically, the runs and the dataset builds no worker holds; see
    ``ujiweb.processing.sweep`` and ``ujiweb.datasets.sweep``."""
    global _sweeper
    # Imported here: this module is imported while Django sets up (ujiweb/__init__.py),
    # before the models the sweep queries can be.
    from ujiweb.datasets.sweep import sweep_builds_once
    from ujiweb.processing.sweep import Sweeper, sweep_once

    _sweeper = Sweeper(passes=(sweep_once, sweep_builds_once)).start()


@worker_shutdown.connect
def _stop_sweeping(**_kwargs):
    if _sweeper is not None:
        _sweeper.stop()
    scratch.leave_worker_folder()
