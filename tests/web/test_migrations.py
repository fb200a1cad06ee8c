"""The migrations describe the models, and moving Consortium to labs kept its table and rows."""

from __future__ import annotations

import io

import pytest
from django.core.management import call_command
from django.db import connection
from django.db.migrations.executor import MigrationExecutor

from ujiweb.labs.models import Consortium, Lab


@pytest.mark.django_db
def test_the_models_need_no_migration_that_is_not_written():
    out = io.StringIO()
    call_command("makemigrations", "--check", "--dry-run", stdout=out)  # SystemExit(1) if not
    assert "No changes detected" in out.getvalue()


def test_consortium_keeps_the_tables_the_sharing_app_created():
    assert Consortium._meta.db_table == "sharing_consortium"
    assert Consortium.labs.through._meta.db_table == "sharing_consortium_labs"


@pytest.mark.django_db(transaction=True)
def test_a_consortium_stored_before_the_move_is_read_after_it():
    before = [
        ("labs", "0001_initial"),
        ("sharing", "0001_initial"),
        ("studies", "0003_file_sessions"),
    ]
    executor = MigrationExecutor(connection)
    executor.migrate(before)
    with connection.cursor() as cursor:
        cursor.execute(
            "INSERT INTO labs_lab (public_id, name, slug, created_at)"
            " VALUES (gen_random_uuid(), 'Old lab', 'old-lab', now()) RETURNING id"
        )
        (lab_id,) = cursor.fetchone()
        cursor.execute(
            "INSERT INTO sharing_consortium (public_id, name, slug, created_at)"
            " VALUES (gen_random_uuid(), 'Old consortium', 'old', now()) RETURNING id"
        )
        (consortium_id,) = cursor.fetchone()
        cursor.execute(
            "INSERT INTO sharing_consortium_labs (consortium_id, lab_id) VALUES (%s, %s)",
            [consortium_id, lab_id],
        )
    executor = MigrationExecutor(connection)
    executor.migrate(executor.loader.graph.leaf_nodes())
    consortium = Consortium.objects.get(slug="old")
    assert list(consortium.labs.all()) == [Lab.objects.get(slug="old-lab")]
