"""The embedded defaults' broker (a SQLite file) is kombu's SQLAlchemy transport polled every
``ujiweb.broker.POLLING_SECONDS``; a broker URL given in the environment keeps its own
scheme's transport. Read in a new process, as a worker or the server reads its settings."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from ujiweb import broker

ROOT = Path(__file__).resolve().parents[2]
PROBE = """
import json, django
django.setup()
from ujiweb.celery import app
connection = app.connection_for_write()
transport = connection.transport
print(json.dumps([type(transport).__module__ + "." + type(transport).__name__,
                  transport.polling_interval, connection.as_uri()]))
"""


def probe(tmp_path: Path, **env: str) -> list:
    base = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "CELERY_BROKER_URL")}
    base |= {"DJANGO_SETTINGS_MODULE": "ujiweb.settings", "UJIWEB_VAR_DIR": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=ROOT, env=base | env, capture_output=True,
        text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_default_broker_is_the_sqlite_file_polled_often(tmp_path):
    name, polling, uri = probe(tmp_path)
    assert name == "ujiweb.broker.Transport"
    assert polling == broker.POLLING_SECONDS < 1.0  # kombu's default: 1 s
    assert uri == f"sqlite:///{tmp_path / 'celery-broker.sqlite3'}"


def test_a_broker_url_from_the_environment_keeps_its_own_transport(tmp_path):
    name, _, uri = probe(tmp_path, CELERY_BROKER_URL="redis://127.0.0.1:6379/9")
    assert name == "kombu.transport.redis.Transport" and uri.endswith("@127.0.0.1:6379/9")
    name, polling, _ = probe(tmp_path, CELERY_BROKER_URL=f"sqla+sqlite:///{tmp_path / 'b.db'}")
    assert name == "kombu.transport.sqlalchemy.Transport" and polling == 1.0
