"""``manage.py demo``: a demo lab and user with one simulated session, already processed.

For trying the application on one machine: the user is ``demo`` with password ``demo``. It
refuses to run with DEBUG off unless ``--force`` is given, so it cannot slip into production.
Running it again changes nothing.
"""

from __future__ import annotations

import datetime as dt
import tempfile
from pathlib import Path

from django.conf import settings
from django.contrib.auth import get_user_model
from django.core.files import File
from django.core.management.base import BaseCommand, CommandError
from django.db import transaction

from kinematics import simulate
from ujiweb.labs import services as labs
from ujiweb.labs.models import Lab, Role
from ujiweb.processing.models import RunStatus
from ujiweb.processing.tasks import process_run
from ujiweb.studies import services as studies
from ujiweb.studies.models import Session, Subject
from ujiweb.studies.services import SubjectSpec, TrialUpload

LAB_NAME = "Demo Lab"


class Command(BaseCommand):
    help = "Create the demo lab, the demo/demo user and a processed simulated session."

    def add_arguments(self, parser):
        parser.add_argument(
            "--force", action="store_true", help="Run even with DEBUG off (a known password!)."
        )
        parser.add_argument(
            "--no-process",
            action="store_true",
            help="Leave the session queued for a worker instead of processing it here.",
        )

    def handle(self, *args, force: bool = False, no_process: bool = False, **options):
        if not settings.DEBUG and not force:
            raise CommandError("The demo user has a known password; run with DEBUG on or --force.")
        User = get_user_model()
        user, created = User.objects.get_or_create(username="demo")
        if created:
            user.set_password("demo")
            user.save()
        lab = Lab.objects.filter(name=LAB_NAME).first() or labs.create_lab(name=LAB_NAME)
        labs.add_member(lab=lab, user=user, role=Role.MANAGER)

        if Session.objects.filter(subject__lab=lab).exists():
            self.stdout.write("Demo lab, user and session already there.")
        else:
            session = self._simulated_session(user, lab)
            self.stdout.write(f"Uploaded simulated session {session.public_id}.")
        run = (
            Session.objects.filter(subject__lab=lab)
            .order_by("created_at")
            .first()
            .runs.order_by("-created_at")
            .first()
        )
        if run is not None and run.status == RunStatus.QUEUED and not no_process:
            # Processed here, in this process, so the pages show curves at once; the message
            # sent on upload is then a no-op for the worker (the run is done).
            process_run.apply(args=[run.pk])
            run.refresh_from_db()
        if run is not None:
            self.stdout.write(f"Demo run {run.public_id}: {run.status}.")
        self.stdout.write("Log in as demo / demo.")

    def _simulated_session(self, user, lab):
        subject = Subject.objects.filter(lab=lab, code="DEMO-01").first() or SubjectSpec(
            code="DEMO-01",
            sex="female",
            age_years=34,
            handedness="right",
            hand_length_mm=182.0,
            hand_breadth_mm=81.0,
            notes="Simulated subject (kinematics.simulate, seed 1).",
        )
        with tempfile.TemporaryDirectory() as tmp:
            paths = simulate.write_session(
                simulate.simulate_session(seed=1, duration_s=6.0, noise_mm=0.2), Path(tmp)
            )
            handles = {role: paths[role].open("rb") for role in ("ref1", "ref2", "task")}
            try:
                with transaction.atomic():
                    return studies.submit_session(
                        user=user,
                        lab=lab,
                        subject=subject,
                        date=dt.date.today(),
                        protocol="Simulated grasp",
                        ref1=File(handles["ref1"], name=paths["ref1"].name),
                        ref2=File(handles["ref2"], name=paths["ref2"].name),
                        trials=[
                            TrialUpload(
                                file=File(handles["task"], name=paths["task"].name),
                                label="Simulated cylinder grasp",
                                grasp_type=2,
                                object_name="Cylinder 30 mm",
                            )
                        ],
                    )
            except studies.Refused as exc:
                raise CommandError(f"The simulated session was refused: {exc}") from exc
            finally:
                for h in handles.values():
                    h.close()
