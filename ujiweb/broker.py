"""The embedded default broker: kombu's SQLAlchemy transport on a SQLite file, polled more
often.

An idle worker of a virtual transport looks at its queue every ``polling_interval`` seconds
(kombu's default: 1 s), so a run uploaded with the embedded defaults waited 0.5 s for its
worker on average, and up to a second. The transport's options cannot change it: kombu's
SQLAlchemy transport hands them to ``sqlalchemy.create_engine``. So the settings name this
transport class instead (``CELERY_BROKER_TRANSPORT``) with the SQLite file's URL.

Measured with one worker (``benchmarks/bench_web.py``, a 60-s task, median of 3; the idle
worker's CPU over 20 s): polled every 1 s, upload to results 0.99 s and 0.4 % of a core
while idle; every 0.25 s, 0.51 s and 1.3 %; every 0.1 s, 0.31 s and 3 %. A quarter of a
second halves the wait for a small cost to a laptop's idle time.
"""

from __future__ import annotations

from kombu.transport import sqlalchemy

#: Seconds between two looks at the queue of an idle worker.
POLLING_SECONDS = 0.25


class Transport(sqlalchemy.Transport):
    """kombu's SQLAlchemy transport, looking at its queue every :data:`POLLING_SECONDS`."""

    polling_interval = POLLING_SECONDS
