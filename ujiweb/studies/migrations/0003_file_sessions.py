"""Link every existing stored file to the session it was uploaded to or computed for."""

from django.db import migrations


def link_files(apps, schema_editor):
    StoredFile = apps.get_model("studies", "StoredFile")
    Session = apps.get_model("studies", "Session")
    Trial = apps.get_model("studies", "Trial")
    ProcessingRun = apps.get_model("processing", "ProcessingRun")
    TrialResult = apps.get_model("processing", "TrialResult")

    pairs: list[tuple[int | None, int]] = []
    for s in Session.objects.values("pk", "ref1_id", "ref2_id"):
        pairs += [(s["ref1_id"], s["pk"]), (s["ref2_id"], s["pk"])]
    pairs += [
        (t["file_id"], t["session_id"]) for t in Trial.objects.values("file_id", "session_id")
    ]
    for r in ProcessingRun.objects.values("session_id", "report_id", "model_file_id"):
        pairs += [(r["report_id"], r["session_id"]), (r["model_file_id"], r["session_id"])]
    for r in TrialResult.objects.values(
        "run__session_id", "angles_id", "angles_csv_id", "mot_id", "trc_id"
    ):
        for key in ("angles_id", "angles_csv_id", "mot_id", "trc_id"):
            pairs.append((r[key], r["run__session_id"]))
    by_session: dict[int, list[int]] = {}
    for file_id, session_id in pairs:
        if file_id is not None:
            by_session.setdefault(session_id, []).append(file_id)
    for session_id, file_ids in by_session.items():
        StoredFile.objects.filter(pk__in=file_ids).update(session_id=session_id)


class Migration(migrations.Migration):
    dependencies = [
        ("studies", "0002_sharing"),
        ("processing", "0001_initial"),
    ]

    operations = [migrations.RunPython(link_files, migrations.RunPython.noop)]
