"""``manage.py requeue_runs``: send again the messages of runs that may have lost theirs.

For operations after a broker was flushed or replaced: queued runs older than ``--minutes``
and running runs whose lease expired get a new message. Duplicates are harmless (the claim
lets one worker run a run).
"""

from __future__ import annotations

import datetime as dt

from django.core.management.base import BaseCommand

from ujiweb.processing import services


class Command(BaseCommand):
    help = "Send again the task messages of stale queued or running runs."

    def add_arguments(self, parser):
        parser.add_argument(
            "--minutes",
            type=float,
            default=10.0,
            help="Queued for longer than this (default 10).",
        )

    def handle(self, *args, minutes: float, **options):
        runs = services.requeue_stale(queued_for=dt.timedelta(minutes=minutes))
        for run in runs:
            self.stdout.write(f"requeued {run.public_id} ({run.status})")
        self.stdout.write(f"{len(runs)} run(s) requeued.")
