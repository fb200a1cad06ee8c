"""Cohort queries on a pooled database: summaries streamed as CSV and Parquet, an aggregate
over everything, and time-normalised curves.

One simulated session is uploaded and processed through the application's services (its
angle archive and 61 summaries are the template); then ``--trials`` trials are added as
rows (sessions of three labs: the user's own, one sharing every session with the user, one
public, so every row goes through the sharing rules) with their summary rows, 61 per trial,
and their stored whole-capture curves (61 per trial, as a finished run stores them), loaded
with PostgreSQL's COPY; then their packed summaries, as a finished run stores them
(``processing.summary_columns.fill``, timed: what the first export after an upgrade pays).
``--archives`` distinct copies of the archive are stored and shared round-robin by the
results, so that the curves read that many different files.

The requests go through the whole Django stack in this process (the test client: URL
routing, authentication, the access policy, the views) and the streamed bodies are read to
the end; the resident memory of the process is sampled after every block. Prints, without
asserting anything, the best of ``--repeat`` runs (wall time, CPU seconds of this process and
of its PostgreSQL backend, which a loaded machine changes less than the wall time; bytes,
rows and memory growth) of:

1. ``GET /api/v1/summaries/?format=csv`` and ``?format=parquet`` of every row, and how much
   the process's resident memory grew while streaming;
2. ``GET /api/v1/summaries/aggregate/?group_by=grasp_type,sex&statistic=rom_robust``;
3. ``GET /api/v1/curves/?format=csv`` of about 1,000 trials x 5 angles x 101 points.

The database is a fresh PostgreSQL database created on ``--postgres`` (named
``--prefix``, then a random suffix) and dropped afterwards unless ``--keep``; ``--only TEXT``
measures only the requests whose label holds TEXT.

Usage::

    python benchmarks/bench_cohort.py --postgres postgres://postgres@127.0.0.1:5432/
        [--trials 10000] [--archives 1000] [--repeat 3] [--keep]
"""

from __future__ import annotations

import argparse
import datetime as dt
import io
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from common import configure, cpu_seconds, drop_database  # noqa: E402  (after the path is set)


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--postgres", required=True, help="server URL; a fresh database is made")
    p.add_argument("--trials", type=int, default=10_000)
    p.add_argument("--archives", type=int, default=1_000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--prefix", default="ujiweb_bench", help="start of the fresh database's name")
    p.add_argument(
        "--reuse",
        nargs=2,
        metavar=("DATABASE", "MEDIA"),
        help="measure again on a database and media folder an earlier run kept (not dropped)",
    )
    p.add_argument(
        "--only", default="", help="measure only the requests whose label holds this text"
    )
    p.add_argument(
        "--keep",
        action="store_true",
        help="keep the database and the media folder, and print their names (for --reuse)",
    )
    return p.parse_args()


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def template(work: Path):
    """Upload and process one 2-second session; returns (user, trial, result)."""
    from django.contrib.auth import get_user_model
    from django.core.files.uploadedfile import SimpleUploadedFile
    from django.core.management import call_command

    from kinematics.simulate import simulate_session, write_session
    from ujiweb.celery import app
    from ujiweb.labs import services as labs
    from ujiweb.labs.models import Role
    from ujiweb.studies import services as studies

    call_command("migrate", verbosity=0)
    app.conf.task_always_eager = True
    paths = write_session(simulate_session(seed=5, duration_s=2.0), work / "capture")
    user = get_user_model().objects.create_user("bench", password="bench-not-secret")
    lab = labs.create_lab(name="Own Lab")
    labs.add_member(lab=lab, user=user, role=Role.CONTRIBUTOR)

    def up(p: Path) -> SimpleUploadedFile:
        return SimpleUploadedFile(p.name, p.read_bytes(), "text/csv")

    session = studies.submit_session(
        user=user,
        lab=lab,
        subject=studies.SubjectSpec(code="T0", sex="female"),
        date=dt.date(2026, 1, 1),
        ref1=up(paths["ref1"]),
        ref2=up(paths["ref2"]),
        trials=[studies.TrialUpload(file=up(paths["task"]), label="Grasp", grasp_type=1)],
    )
    trial = session.trials.get()
    return user, lab, trial, trial.results.get()


def populate(user, own, trial, result, n: int, n_archives: int) -> None:
    from django.core.files.storage import default_storage
    from django.db import connection, transaction

    from ujiweb.labs import services as labs
    from ujiweb.processing import summary_columns
    from ujiweb.processing.models import AngleSummary, ProcessingRun, RunStatus, TrialResult
    from ujiweb.studies.models import Session, StoredFile, Subject, Trial, Visibility

    t0 = time.perf_counter()
    sharer, public = labs.create_lab(name="Sharing Lab"), labs.create_lab(name="Public Lab")
    with result.angles.file.open("rb") as f:
        archive = f.read()
    archives = []
    for i in range(n_archives):
        name = default_storage.save(f"bench/archive_{i:05d}.npz", io.BytesIO(archive))
        archives.append(
            StoredFile(
                lab=own, session=trial.session, kind="angles", file=name,
                original_name="a.npz", size=len(archive), sha256="0" * 64,
            )
        )  # fmt: skip
    per_session = 10
    with transaction.atomic():
        StoredFile.objects.bulk_create(archives)
        subjects, sessions = [], []
        labs_of = [own if i % 5 < 2 else sharer if i % 5 < 4 else public for i in range(n // 10)]
        for i, lab in enumerate(labs_of):
            # A subject per four sessions, and one for each lab's first session whatever
            # --trials is.
            if i % 4 == 0 or all(s.lab != lab for s in subjects):
                subjects.append(
                    Subject(lab=lab, code=f"S{i:05d}", sex=("female", "male")[i % 8 // 4],
                            age_years=20 + i % 50, hand_length_mm=170 + i % 30)
                )  # fmt: skip
        Subject.objects.bulk_create(subjects)
        pool: dict[int, list] = {}
        for s in subjects:
            pool.setdefault(s.lab_id, []).append(s)
        for i, lab in enumerate(labs_of):
            sessions.append(
                Session(
                    subject=pool[lab.pk][i % len(pool[lab.pk])],
                    date=dt.date(2025, 1, 1) + dt.timedelta(days=i % 365),
                    protocol="SHAP", ref1=trial.session.ref1, ref2=trial.session.ref2,
                    visibility=(Visibility.LABS if lab == sharer else
                                Visibility.PUBLIC if lab == public else Visibility.PRIVATE),
                )
            )  # fmt: skip
        Session.objects.bulk_create(sessions)
        through = Session.shared_with.through
        through.objects.bulk_create(
            [through(session_id=s.pk, lab_id=own.pk) for s in sessions if s.visibility == "labs"]
        )
        runs = ProcessingRun.objects.bulk_create(
            [
                ProcessingRun(
                    session=s, status=RunStatus.SUCCEEDED, progress=1.0,
                    parameters=result.run.parameters, code_version=result.run.code_version,
                )
                for s in sessions
            ]
        )  # fmt: skip
        trials = Trial.objects.bulk_create(
            [
                Trial(session=s, position=k, file=trial.file, label=f"Task {k % 5}",
                      grasp_type=1 + (k * 7 + j) % 33, repetition=1 + k % 3)
                for j, s in enumerate(sessions)
                for k in range(per_session)
            ]
        )  # fmt: skip
        run_of = {r.session_id: r for r in runs}
        results = TrialResult.objects.bulk_create(
            [
                TrialResult(
                    run=run_of[t.session_id], trial=t, name=t.label, n_frames=result.n_frames,
                    rate_hz=result.rate_hz, first_frame=result.first_frame,
                    angles=archives[i % n_archives], qc=result.qc,
                )
                for i, t in enumerate(trials)
            ]
        )  # fmt: skip
        fields = ["angle", "group", "minimum", "maximum", "mean", "range_of_motion", "sd",
                  "p2_5", "p97_5", "n_valid", "n_filled"]  # fmt: skip
        rows = list(AngleSummary.objects.filter(trial_result=result).values_list(*fields))
        with connection.cursor() as cursor:
            raw = cursor.cursor
            columns = ", ".join(f'"{c}"' for c in ["trial_result_id", *fields])
            with raw.copy(f"COPY processing_anglesummary ({columns}) FROM STDIN") as copy:
                for k, r in enumerate(results):
                    shift = (k % 97) / 10.0  # different numbers per trial
                    for row in rows:
                        a, g, lo, hi, mean, rom, sd, p2, p97, nv, nf = row
                        if lo is not None:
                            lo, hi, mean, p2, p97 = (
                                lo + shift,
                                hi + shift,
                                mean + shift,
                                p2 + shift,
                                p97 + shift,
                            )
                        copy.write_row((r.pk, a, g, lo, hi, mean, rom, sd, p2, p97, nv, nf))
        copy_curves(result, results)
        t1 = time.perf_counter()
        summary_columns.fill([r.pk for r in results])
        print(f"packed summaries of {len(results):,} results in {time.perf_counter() - t1:.1f} s")
        with connection.cursor() as cursor:
            cursor.execute("ANALYZE")
    total = AngleSummary.objects.count()
    print(
        f"{len(trials):,} trials ({total:,} summary rows) in {len(sessions):,} sessions of three "
        f"labs, {n_archives:,} angle archives, added in {time.perf_counter() - t0:.0f} s"
    )


def copy_curves(result, results) -> None:
    """Every result gets the whole-capture curves of the template (their archives are copies
    of its archive), as a finished run stores them."""
    from django.db import connection

    from ujiweb.processing import curves
    from ujiweb.processing.models import ResultCurve, TrialResult

    rows = list(ResultCurve.objects.filter(trial_result=result).values_list("angle", "values"))
    with connection.cursor() as cursor:
        raw = cursor.cursor
        sql = "COPY processing_resultcurve (trial_result_id, angle, values) FROM STDIN"
        with raw.copy(sql) as copy:
            for r in results:
                if r.pk != result.pk:
                    for angle, values in rows:
                        copy.write_row((r.pk, angle, bytes(values)))
    TrialResult.objects.update(curve_points=curves.POINTS)


def database_cpu() -> float:
    """CPU seconds so far of the PostgreSQL backend serving this process's connection (it
    runs on this machine: its /proc entry); NaN where that cannot be read."""
    from django.db import connection

    with connection.cursor() as cursor:
        cursor.execute("SELECT pg_backend_pid()")
        pid = cursor.fetchone()[0]
    try:
        return cpu_seconds(pid)
    except OSError:
        return float("nan")


def fetch(client, url: str) -> tuple[float, float, float, int, float, int | None]:
    """(seconds, CPU seconds of this process, CPU seconds of its database backend, bytes,
    memory growth in MB, rows of a CSV or Parquet body) of one request read to the end."""
    start_rss = peak = rss_mb()
    d0 = database_cpu()
    t0, c0 = time.perf_counter(), time.process_time()
    response = client.get(url)
    if response.status_code != 200:
        raise SystemExit(f"{url}: {response.status_code} {response.content[:300]!r}")
    size, lines, tail = 0, 0, []
    parquet = "parquet" in url
    if response.streaming:
        for block in response.streaming_content:
            size += len(block)
            if parquet:
                tail = [*tail, block][-2:]  # the footer is in the last bytes
            else:
                lines += block.count(b"\n")
            peak = max(peak, rss_mb())
    else:
        size = len(response.content)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    db = database_cpu() - d0
    rows = None
    if response.streaming:
        rows = lines - 1 if not parquet else parquet_rows(b"".join(tail))
    return seconds, cpu, db, size, peak - start_rss, rows


def parquet_rows(tail: bytes) -> int:
    """Rows of a Parquet file from its last bytes (the footer)."""
    import pyarrow.parquet as pq

    length = int.from_bytes(tail[-8:-4], "little")
    footer = tail[-8 - length :]
    padded = b"PAR1" + footer  # read_metadata wants a file: the footer is all it reads
    return pq.read_metadata(io.BytesIO(padded)).num_rows


def measure(user, repeat: int, only: str = "") -> None:
    from django.test import Client

    client = Client(HTTP_HOST="127.0.0.1")
    client.force_login(user)
    runs = [
        ("summaries, every row, CSV", "/api/v1/summaries/?format=csv"),
        ("summaries, every row, Parquet", "/api/v1/summaries/?format=parquet"),
        ("aggregate over everything (grasp_type x sex, rom_robust)",
         "/api/v1/summaries/aggregate/?group_by=grasp_type,sex&statistic=rom_robust"),
        ("curves, grasp types 1-4, 5 angles x 101 points, CSV",
         "/api/v1/curves/?grasp_type=1,2,3,4&angle=mcp2_flexion,pip2_flexion,dip2_flexion,"
         "cmc1_flexion,mcp1_flexion&format=csv"),
        ("curves aggregated by grasp type (same trials)",
         "/api/v1/curves/?grasp_type=1,2,3,4&angle=mcp2_flexion,pip2_flexion,dip2_flexion,"
         "cmc1_flexion,mcp1_flexion&aggregate=grasp_type"),
    ]  # fmt: skip
    counts = client.get("/explore/counts.json?grasp_type=1,2,3,4").json()
    print(f"curves cover {counts['trials']:,} trials of {counts['subjects']:,} subjects")
    for label, url in runs:
        if only not in label:
            continue
        best = None
        for _ in range(repeat):
            got = fetch(client, url)
            best = got if best is None or got[0] < best[0] else best
        seconds, cpu, db, size, grew, rows = best
        print(
            f"{label}: {seconds:.2f} s (CPU: {cpu:.2f} s this process, {db:.2f} s its "
            "database backend), "
            f"{size / 2**20:.1f} MB{'' if rows is None else f', {rows:,} rows'}, "
            f"memory +{grew:.0f} MB"
        )
    print(f"load average: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


def main() -> None:
    args = parse_args()
    # One database connection for every request, so that its backend's CPU time can be read
    # after each one (a connection closed at the end of a request takes its figures along).
    os.environ["DATABASE_CONN_MAX_AGE"] = "600"
    if args.reuse:
        database, media = args.reuse
        os.environ.update(
            DJANGO_SETTINGS_MODULE="ujiweb.settings",
            DATABASE_URL=f"{args.postgres.rstrip('/')}/{database}",
            UJIWEB_MEDIA_ROOT=media,
        )
        import django
        from django.contrib.auth import get_user_model

        django.setup()
        measure(get_user_model().objects.get(username="bench"), args.repeat, args.only)
        return
    work = Path(tempfile.mkdtemp(prefix="bench-cohort-"))
    name = None
    try:
        name = configure(args.postgres, work, args.prefix, CELERY_BROKER_URL=None)
        user, own, trial, result = template(work)
        populate(user, own, trial, result, args.trials, args.archives)
        measure(user, args.repeat, args.only)
    finally:
        from django.db import connections

        connections.close_all()
        if args.keep:
            print(f"kept: --reuse {name} {work / 'media'}")
        else:
            if name:
                drop_database(args.postgres, name)
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
