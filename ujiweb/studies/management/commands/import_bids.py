"""``manage.py import_bids ROOT --lab LAB [--owner USER]``: a Motion-BIDS tree written by
this application (a dataset version's ``bids.zip``, or the folder it unzips to) into a lab.

Every session of the tree is uploaded as ``--owner`` (a contributor or manager of the lab;
the lab's only manager when not given) through the upload service, checked like an upload,
and queued for processing with the options its derived angles were computed with. A
session already stored for its subject (the same files, by SHA-256) is skipped with a line
saying so, so running the command twice imports nothing twice. Sessions the checks refuse
are listed with the reasons; the command then exits with status 1, the others imported.
``--store-anyway REASON`` stores sessions that only the quality checks refuse, as the
upload form's "Store anyway" does.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from django.contrib.auth import get_user_model
from django.core.management.base import BaseCommand, CommandError

from kinematics.errors import KinematicsInputError
from ujiweb.labs.models import Lab, Membership, Role
from ujiweb.studies import files
from ujiweb.studies.services.bids_import import ImportReport, import_tree


class Command(BaseCommand):
    help = "Import a Motion-BIDS tree (a dataset's bids.zip or its folder) into a lab."

    def add_arguments(self, parser):
        parser.add_argument("root", help="The tree's folder, or a bids.zip.")
        parser.add_argument("--lab", required=True, help="The name of the lab to import into.")
        parser.add_argument(
            "--owner",
            help="Username of the contributor or manager uploading (default: the lab's only "
            "manager).",
        )
        parser.add_argument(
            "--store-anyway",
            default="",
            metavar="REASON",
            help="Store sessions that only the quality checks refuse, with this reason.",
        )

    def handle(self, *args, root: str, lab: str, owner: str | None, store_anyway: str, **kw):
        target = _lab(lab)
        user = _owner(target, owner)
        source = Path(root)
        if not source.exists():
            raise CommandError(f"{source}: no such file or folder")
        with files.staging_dir() as directory:
            tree = _unzipped(source, directory) if source.is_file() else source
            try:
                report = import_tree(user=user, lab=target, root=tree, override_reason=store_anyway)
            except KinematicsInputError as exc:
                # a zip's tree is named by the zip, not by the folder it was unpacked in
                raise CommandError(str(exc).replace(str(tree), str(source))) from None
        self._print(report, target)
        if report.refused:
            raise CommandError(
                f"{len(report.refused)} session(s) refused; fix what is said above and run "
                "the command again (the sessions imported are skipped then)"
            )

    def _print(self, report: ImportReport, lab: Lab) -> None:
        for done in report.imported:
            session = done.session
            assert session is not None
            run = session.runs.get()
            options = ", ".join(f"{k}={v}" for k, v in run.parameters.items())
            self.stdout.write(
                f"imported {done.where}: session {session.public_id} of {session.date:%Y-%m-%d}, "
                f"{session.trials.count()} trial(s); run {run.public_id} queued ({options})"
            )
        for skipped in report.skipped:
            self.stdout.write(f"skipped {skipped.where}: {skipped.message}")
        for refused in report.refused:
            for p in refused.problems:
                named = f" ({p.file_name})" if p.file_name else ""
                self.stderr.write(f"refused {refused.where}{named}: {p.message}")
        self.stdout.write(
            f"{report.dataset!r} into {lab.name}: {len(report.imported)} session(s) imported, "
            f"{len(report.skipped)} skipped (already stored), {len(report.refused)} refused."
        )


def _lab(name: str) -> Lab:
    found = Lab.objects.filter(name=name).first()
    if found is None:
        names = ", ".join(
            repr(n) for n in Lab.objects.order_by("name").values_list("name", flat=True)
        )
        raise CommandError(f"no lab named {name!r}; the labs are: {names or 'none'}")
    return found


def _owner(lab: Lab, username: str | None):
    uploaders = Membership.objects.filter(lab=lab, role__in=[Role.CONTRIBUTOR, Role.MANAGER])
    if username is None:
        managers = list(uploaders.filter(role=Role.MANAGER).select_related("user"))
        if len(managers) != 1:
            raise CommandError(
                f"lab {lab.name!r} has {len(managers)} managers; name the uploading user "
                "with --owner"
            )
        return managers[0].user
    user = get_user_model().objects.filter(username=username).first()
    if user is None:
        raise CommandError(f"no user named {username!r}")
    if not uploaders.filter(user=user).exists():
        raise CommandError(
            f"user {username!r} is not a contributor or manager of lab {lab.name!r}; "
            "expected someone who may upload there"
        )
    return user


def _unzipped(path: Path, directory: Path) -> Path:
    """The tree inside the zip ``path``, unpacked in ``directory`` (at its root, or in the
    one folder the zip holds)."""
    try:
        with zipfile.ZipFile(path) as z:
            z.extractall(directory)  # names with ".." or an absolute path stay inside
    except zipfile.BadZipFile:
        raise CommandError(f"{path}: not a zip file; expected a bids.zip or a folder") from None
    if not (directory / "dataset_description.json").is_file():
        inner = [p for p in directory.iterdir() if p.is_dir()]
        if len(inner) == 1:
            return inner[0]
    return directory
