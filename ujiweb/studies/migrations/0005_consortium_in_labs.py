"""Session.consortium points at labs.Consortium, the same table: the model's state only."""

import django.db.models.deletion
from django.db import migrations, models


class Migration(migrations.Migration):
    dependencies = [
        ("labs", "0002_consortium"),
        ("studies", "0004_option_help_texts"),
    ]

    operations = [
        migrations.SeparateDatabaseAndState(
            state_operations=[
                migrations.AlterField(
                    model_name="session",
                    name="consortium",
                    field=models.ForeignKey(
                        blank=True,
                        null=True,
                        on_delete=django.db.models.deletion.PROTECT,
                        related_name="sessions",
                        to="labs.consortium",
                    ),
                ),
            ],
            database_operations=[],
        ),
    ]
