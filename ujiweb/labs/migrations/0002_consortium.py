"""Consortium moves from the sharing app to labs: the model's state only.

The table (``sharing_consortium``, with ``sharing_consortium_labs``) and its rows stay as
they are; ``db_table`` keeps the name. ``sharing.0002`` removes the old model's state.
"""

import uuid

from django.db import migrations, models


class Migration(migrations.Migration):
    dependencies = [
        ("labs", "0001_initial"),
        ("sharing", "0001_initial"),  # the table exists
    ]

    operations = [
        migrations.SeparateDatabaseAndState(
            state_operations=[
                migrations.CreateModel(
                    name="Consortium",
                    fields=[
                        (
                            "id",
                            models.BigAutoField(
                                auto_created=True,
                                primary_key=True,
                                serialize=False,
                                verbose_name="ID",
                            ),
                        ),
                        (
                            "public_id",
                            models.UUIDField(default=uuid.uuid4, editable=False, unique=True),
                        ),
                        ("name", models.CharField(max_length=200, unique=True)),
                        ("slug", models.SlugField(max_length=64, unique=True)),
                        ("created_at", models.DateTimeField(auto_now_add=True)),
                        (
                            "labs",
                            models.ManyToManyField(
                                blank=True, related_name="consortia", to="labs.lab"
                            ),
                        ),
                    ],
                    options={
                        "verbose_name_plural": "consortia",
                        "db_table": "sharing_consortium",
                        "ordering": ["name"],
                    },
                ),
            ],
            database_operations=[],
        ),
    ]
