"""Consortium now lives in labs (labs.0002): forget the model here, keep its table."""

from django.db import migrations


class Migration(migrations.Migration):
    dependencies = [
        ("sharing", "0001_initial"),
        ("studies", "0005_consortium_in_labs"),  # no state refers to it any more
    ]

    operations = [
        migrations.SeparateDatabaseAndState(
            state_operations=[migrations.DeleteModel(name="Consortium")],
            database_operations=[],
        ),
    ]
