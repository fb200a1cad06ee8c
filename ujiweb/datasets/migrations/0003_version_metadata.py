from django.db import migrations, models

# The cited fields (ujiweb.datasets.models.CITED), spelled out: a migration must not follow
# later changes of the model's code.
CITED = (
    "title",
    "description",
    "authors",
    "licence",
    "how_to_cite",
    "funding",
    "ethics",
    "keywords",
    "doi",
)


def snapshot(apps, schema_editor):
    """The versions frozen before the snapshot existed keep what their dataset cites now:
    no edit was possible before it."""
    DatasetVersion = apps.get_model("datasets", "DatasetVersion")
    for version in DatasetVersion.objects.select_related("dataset").iterator():
        version.metadata = {name: getattr(version.dataset, name) for name in CITED}
        version.save(update_fields=["metadata"])


class Migration(migrations.Migration):
    dependencies = [
        ("datasets", "0002_build_recovery"),
    ]

    operations = [
        migrations.AddField(
            model_name="datasetversion",
            name="metadata",
            field=models.JSONField(default=dict),
        ),
        migrations.RunPython(snapshot, migrations.RunPython.noop),
    ]
