"""``manage.py reprocess_outdated``: compute again the sessions an upgrade made outdated.

A session is outdated when its newest succeeded run was computed by another code version than
this one and it has no queued or running run (see ``selectors.outdated_sessions``). The
command keeps at most ``--max-queued`` of its runs waiting in the queue, so a new upload
waits behind at most that many: each pass counts the upgrade runs still queued and tops up
to the limit. Without ``--follow`` it makes one pass and exits (for cron); with it, it passes
again every ``--every`` seconds until no outdated session is left.
"""

from __future__ import annotations

import time

from django.core.management.base import BaseCommand, CommandError

from ujiweb.labs.models import Lab
from ujiweb.processing import selectors, services
from ujiweb.processing.models import ACTIVE_STATUSES, ProcessingRun
from ujiweb.processing.version import code_version


class Command(BaseCommand):
    help = "Queue new runs of the sessions computed by another code version, a few at a time."

    def add_arguments(self, parser):
        parser.add_argument(
            "--max-queued",
            type=int,
            default=2,
            help="Upgrade runs waiting in the queue at once (default 2).",
        )
        parser.add_argument(
            "--follow",
            action="store_true",
            help="Keep topping up until no outdated session is left.",
        )
        parser.add_argument(
            "--every",
            type=float,
            default=5.0,
            help="Seconds between checks with --follow (default 5).",
        )
        parser.add_argument(
            "--dry-run", action="store_true", help="List what would be queued; queue nothing."
        )
        parser.add_argument("--lab", metavar="SLUG", help="Only the sessions of this lab.")

    def handle(
        self,
        *args,
        max_queued: int,
        follow: bool,
        every: float,
        dry_run: bool,
        lab: str | None,
        **options,
    ):
        if max_queued < 1:
            raise CommandError("--max-queued must be at least 1.")
        if every <= 0:
            raise CommandError("--every must be positive.")
        only = None
        if lab is not None:
            only = Lab.objects.filter(slug=lab).first()
            if only is None:
                raise CommandError(f"No lab with the slug {lab!r}.")
        version = code_version()
        if dry_run:
            self._dry_run(version, max_queued, only)
            return

        queued: dict[int, ProcessingRun] = {}  # session pk -> the run this command queued
        last = None
        while True:
            room = max_queued - services.upgrade_runs_queued(lab=only)
            for run in services.queue_outdated(limit=room, lab=only, skip=queued.keys()):
                queued[run.session_id] = run
                self.stdout.write(f"queued {run.public_id} for {self._label(run)}")
            if not follow:
                break
            left = selectors.outdated_sessions(version, lab=only).exclude(pk__in=list(queued))
            n_left = left.count()
            n_active = ProcessingRun.objects.filter(
                pk__in=[r.pk for r in queued.values()], status__in=ACTIVE_STATUSES
            ).count()
            progress = (len(queued) - n_active, n_active, n_left)
            if progress != last:
                self.stdout.write(
                    f"{progress[0]} run(s) finished, {n_active} queued or running, "
                    f"{n_left} outdated session(s) left."
                )
                last = progress
            if n_left == 0 and n_active == 0:
                break
            self._wait(every)
        self.stdout.write(f"{len(queued)} session(s) queued for reprocessing ({version}).")

    def _dry_run(self, version: str, max_queued: int, lab: Lab | None) -> None:
        outdated = selectors.outdated_sessions(version, lab=lab)
        room = max(0, max_queued - services.upgrade_runs_queued(lab=lab))
        chosen = list(outdated[:room])
        for session in chosen:
            self.stdout.write(
                f"would queue {self._session_label(session)} (computed by {session.done_version})"
            )
        self.stdout.write(
            f"{len(chosen)} session(s) would be queued now; "
            f"{outdated.count()} outdated in all ({version})."
        )

    def _wait(self, seconds: float) -> None:
        time.sleep(seconds)

    @staticmethod
    def _session_label(session) -> str:
        return f"session {session.public_id} ({session.subject.lab.slug}: {session})"

    def _label(self, run: ProcessingRun) -> str:
        return self._session_label(run.session)
