"""Celery tasks. Thin: claim, hand over to the runner, map the outcome to the run's state."""

from __future__ import annotations

from celery import shared_task


@shared_task(name="processing.process_run", bind=True)
def process_run(self, run_id: int) -> str:
    raise NotImplementedError
