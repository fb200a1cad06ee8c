"""Runs survive the faults of a production day, with no one running a command to rescue them.

A batch of sessions is uploaded through the API of a real gunicorn server to two real Celery
workers; the broker is a Redis server of this test's own and the database is reached through a
TCP proxy the test can cut. While runs are queued and in flight the test kills a pool process,
kills a worker's main process (a supervisor starts it again), cuts the database, drops its
connections three times, kills and restarts Redis, and uploads and re-runs while Redis is
down. Then, with nothing done by hand: every run succeeded, each trial has exactly one result
per run, byte for byte what the library writes for the same files, and no temporary folder or
stored file is left that no row refers to. How long each recovery took is printed.

``UJIWEB_FAULT_SESSIONS`` and ``UJIWEB_FAULT_ROUNDS`` make it larger (benchmarks/bench_faults.py
runs 100 sessions under 18 faults); ``UJIWEB_FAULT_REPORT`` names a JSON file for the figures.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path

import pytest
import requests

from kinematics import pipeline
from ujiweb.api import services as tokens
from ujiweb.processing.models import ACTIVE_STATUSES, ProcessingRun, RunStatus, TrialResult
from ujiweb.studies.models import Session, StoredFile

from .conftest import QUEUE, SimFiles, Worker, test_database_url, write_sim
from .faults import RedisServer, TcpProxy, WebServer, WorkerSlot, client_module

pytestmark = [pytest.mark.integration, pytest.mark.faults, pytest.mark.django_db(transaction=True)]

SESSIONS = int(os.environ.get("UJIWEB_FAULT_SESSIONS", "12"))
ROUNDS = int(os.environ.get("UJIWEB_FAULT_ROUNDS", "1"))
OUTAGE_S = float(os.environ.get("UJIWEB_FAULT_OUTAGE_SECONDS", "5"))
RECOVERY_DEADLINE_S = float(os.environ.get("UJIWEB_FAULT_DEADLINE_SECONDS", "60"))
KINDS = [
    "pool process killed",
    "worker main process killed",
    "database outage",
    "database connections dropped 3 times",
    "Redis killed and restarted",
    "uploads and a re-run while Redis is down",
]
# What a worker of the fault rig is told: short leases and sweeps, so recoveries take
# seconds; the broker's own visibility timeout keeps its shipped value.
WORKER_ENV = {
    "UJIWEB_RUN_LEASE_SECONDS": "3",
    "UJIWEB_RUN_RETRY_DELAY_SECONDS": "1",
    "UJIWEB_RUN_SWEEP_SECONDS": "1",
    "UJIWEB_RUN_REQUEUE_SECONDS": "5",
}


@dataclasses.dataclass
class Rig:
    redis: RedisServer
    proxy: TcpProxy
    slots: list[WorkerSlot]
    web: WebServer
    tmp: Path
    api: object


@pytest.fixture
def rig(transactional_db, tmp_path, media_root, user, lab):
    redis = RedisServer(tmp_path / "redis").start()
    direct = test_database_url()
    host_port = direct.split("@", 1)[1].split("/", 1)[0]
    host, port = host_port.rsplit(":", 1)
    proxy = TcpProxy((host, int(port)))
    proxied = direct.replace(f"@{host_port}/", f"@127.0.0.1:{proxy.port}/")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {"CELERY_BROKER_URL": redis.url, "TMPDIR": str(tmp), **WORKER_ENV}

    def make(i: int):
        return lambda: Worker(db_url=proxied, media=media_root, log=tmp_path / f"w{i}.log", **env)

    slots = [WorkerSlot(make(i)) for i in range(2)]
    web_env = {
        **os.environ,
        **env,
        "DATABASE_URL": proxied,
        "UJIWEB_MEDIA_ROOT": str(media_root),
        "UJIWEB_PROCESSING_QUEUE": QUEUE,
        "UJIWEB_VAR_DIR": str(tmp_path),
        "DJANGO_ALLOWED_HOSTS": "127.0.0.1",
        "TMPDIR": str(tmp_path),
    }
    web = WebServer(web_env, tmp_path / "web.log").start()
    _, key = tokens.create_token(user=user, name="faults")
    api = client_module().Api(web.url, key, retries=8)
    try:
        yield Rig(redis, proxy, slots, web, tmp, api)
    finally:
        web.stop()
        for slot in slots:
            slot.stop()
        proxy.close()
        redis.stop()


@dataclasses.dataclass
class Fault:
    kind: str
    ended: float = 0.0
    affected: set[int] = dataclasses.field(default_factory=set)
    recovered_s: float | None = None
    lost: int = 0
    note: str = ""


def active_runs(lab) -> set[int]:
    return set(
        ProcessingRun.objects.filter(
            session__subject__lab=lab, status__in=ACTIVE_STATUSES
        ).values_list("pk", flat=True)
    )


def running_run(lab, timeout: float = 30.0) -> ProcessingRun | None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        run = ProcessingRun.objects.filter(
            session__subject__lab=lab, status=RunStatus.RUNNING, claim_token__isnull=False
        ).first()
        if run is not None:
            return run
        time.sleep(0.01)
    return None


class Uploader:
    def __init__(self, rig: Rig, lab, sims: list[SimFiles]):
        self.rig, self.lab, self.sims = rig, lab, sims
        self.used: dict[str, SimFiles] = {}  # session public id -> the files it was made of
        self.count = 0
        self.refused: list[str] = []

    def upload(self) -> None:
        sim = self.sims[self.count % len(self.sims)]
        self.count += 1
        data = {
            "lab": str(self.lab.public_id),
            "date": "2026-05-04",
            "subject_code": f"F{self.count:03d}",
            "hand_length_mm": "183",
            "trials": json.dumps([{"label": "Cylinder grasp", "grasp_type": 1}]),
        }
        paths = [sim.ref1, sim.ref2, sim.task]
        handles = [p.open("rb") for p in paths]
        try:
            files = [(field, (p.name, h)) for field, p, h in zip(
                ["ref1", "ref2", "tasks"], paths, handles, strict=True
            )]  # fmt: skip
            body = self.rig.api.request("POST", "sessions/", data=data, files=files).json()
        except Exception as exc:  # a refused upload is a figure of the report
            self.refused.append(f"{type(exc).__name__}: {exc}"[:200])
            return
        finally:
            for h in handles:
                h.close()
        self.used[body["id"]] = sim

    def rerun_a_finished_session(self) -> None:
        done = ProcessingRun.objects.filter(
            session__subject__lab=self.lab, status=RunStatus.SUCCEEDED
        ).exclude(session__runs__status__in=ACTIVE_STATUSES)
        run = done.select_related("session").first()
        if run is None:
            return
        try:
            self.rig.api.request("POST", f"sessions/{run.session.public_id}/reprocess/", json={})
        except Exception as exc:
            self.refused.append(f"re-run: {type(exc).__name__}: {exc}"[:200])


def probe_during_outage(rig: Rig) -> dict:
    """What the API answers while the database is unreachable."""
    response = requests.get(rig.web.url + "/api/v1/runs/", headers=rig.api.http.headers, timeout=30)
    return {"status": response.status_code, "retry_after": response.headers.get("Retry-After")}


def inject(
    kind: str, rig: Rig, lab, uploader: Uploader, n: int, probes: list, stuck: set[int]
) -> Fault:
    """Upload ``n`` sessions, inject the fault, and wait for the runs it struck.

    Runs ``stuck`` after an earlier fault are left out of this one's figures, and the runs
    this one leaves unfinished at its deadline join them.
    """
    fault = Fault(kind)
    for _ in range(n if kind != KINDS[5] else n // 2):
        uploader.upload()
    fault.affected = active_runs(lab)
    if kind == KINDS[0]:
        run = running_run(lab)
        if run is None:
            fault.note = "no run was in flight"
        else:
            os.kill(int(run.worker.rsplit(":", 1)[1]), 9)
    elif kind == KINDS[1]:
        run = running_run(lab)
        pid = int(run.worker.rsplit(":", 1)[1]) if run else None
        slot = next((s for s in rig.slots if pid in s.pids()), rig.slots[0])
        if run is None:
            fault.note = "no run was in flight"
        slot.kill_main()
        fault.ended = time.monotonic()
        slot.restart()
    elif kind == KINDS[2]:
        running_run(lab, timeout=5)
        rig.proxy.cut()
        probes.append(probe_during_outage(rig))
        time.sleep(OUTAGE_S)
        rig.proxy.restore()
    elif kind == KINDS[3]:
        for _ in range(3):
            running_run(lab, timeout=5)
            rig.proxy.drop()
            time.sleep(0.3)
    elif kind == KINDS[4]:
        rig.redis.kill()
        time.sleep(2)
        rig.redis.start()
    elif kind == KINDS[5]:
        rig.redis.kill()
        for _ in range(n - n // 2):
            uploader.upload()
        uploader.rerun_a_finished_session()
        time.sleep(1)
        rig.redis.start()
    fault.ended = fault.ended or time.monotonic()
    fault.affected = (fault.affected | active_runs(lab)) - stuck
    deadline = fault.ended + RECOVERY_DEADLINE_S
    while time.monotonic() < deadline:
        left = ProcessingRun.objects.filter(pk__in=fault.affected, status__in=ACTIVE_STATUSES)
        if not left.exists():
            fault.recovered_s = time.monotonic() - fault.ended
            break
        time.sleep(0.1)
    else:
        lost = set(
            ProcessingRun.objects.filter(
                pk__in=fault.affected, status__in=ACTIVE_STATUSES
            ).values_list("pk", flat=True)
        )
        fault.lost = len(lost)
        stuck |= lost
    return fault


def library_outputs(sim: SimFiles, folder: Path) -> dict[str, bytes]:
    captures = [pipeline.read(p, name=p.name) for p in (sim.ref1, sim.ref2, sim.task)]
    result = pipeline.process_session(*captures[:2], captures[2:], pipeline.ProcessOptions())
    return {p.name: p.read_bytes() for p in pipeline.write_outputs(result, folder)}


def leftovers(tmp: Path) -> list[str]:
    return sorted(p.name for p in tmp.iterdir())


def orphaned_files(lab, media_root: Path) -> list[str]:
    on_disk = {
        str(p.relative_to(media_root))
        for p in (media_root / "labs" / str(lab.public_id)).rglob("*")
        if p.is_file()
    }
    referred = set(StoredFile.objects.filter(lab=lab).values_list("file", flat=True))
    return sorted(on_disk - referred) + [f"missing: {n}" for n in sorted(referred - on_disk)]


def report_text(faults: list[Fault], summary: dict) -> str:
    lines = ["", "fault (runs it struck; time until all of them finished; runs left unfinished)"]
    for f in faults:
        took = f"{f.recovered_s:8.1f} s" if f.recovered_s is not None else "     never"
        lines.append(f"{f.kind:42s} {len(f.affected):8d}  {took}   {f.lost:4d}  {f.note}")
    lines += [f"{k}: {v}" for k, v in summary.items()]
    return "\n".join(lines)


def test_every_run_survives_killed_workers_and_database_and_broker_outages(
    rig, lab, media_root, tmp_path, capsys
):
    sims = [write_sim(tmp_path / f"sim{seed}", seed=seed, duration_s=20.0) for seed in (3, 4)]
    expected = {s: library_outputs(s, tmp_path / f"lib{i}") for i, s in enumerate(sims)}
    uploader = Uploader(rig, lab, sims)
    schedule = KINDS * ROUNDS
    per_fault = max(2, SESSIONS // len(schedule))
    faults: list[Fault] = []
    probes: list[dict] = []
    stuck: set[int] = set()
    started = time.monotonic()
    for k, kind in enumerate(schedule):
        n = per_fault if k < len(schedule) - 1 else max(2, SESSIONS - uploader.count)
        faults.append(inject(kind, rig, lab, uploader, n, probes, stuck))
    deadline = time.monotonic() + RECOVERY_DEADLINE_S
    while active_runs(lab) and time.monotonic() < deadline:
        time.sleep(0.2)
    runs = list(ProcessingRun.objects.filter(session__subject__lab=lab).select_related("session"))
    for slot in rig.slots:
        slot.stop()  # warm shutdown: a worker removes its own temporary files
    states: dict[str, int] = {}
    for run in runs:
        states[run.status] = states.get(run.status, 0) + 1
    summary = {
        "sessions uploaded": len(uploader.used),
        "runs": len(runs),
        "runs by state": states,
        "runs lost (not succeeded)": sum(r.status != RunStatus.SUCCEEDED for r in runs),
        "uploads refused": uploader.refused,
        "API during the database outage": probes,
        "temporary files left": leftovers(rig.tmp),
        "stored files no row refers to": orphaned_files(lab, media_root),
        "worker restarts": sum(s.restarts for s in rig.slots),
        "wall time": f"{time.monotonic() - started:.1f} s",
    }
    with capsys.disabled():
        print(report_text(faults, summary))
    if os.environ.get("UJIWEB_FAULT_REPORT"):
        Path(os.environ["UJIWEB_FAULT_REPORT"]).write_text(
            json.dumps(
                {
                    "faults": [
                        dataclasses.asdict(f) | {"affected": len(f.affected)} for f in faults
                    ],
                    "summary": summary,
                },
                indent=1,
            )  # fmt: skip
        )

    assert len(uploader.used) == uploader.count, uploader.refused
    assert Session.objects.filter(subject__lab=lab).count() == len(uploader.used)
    failed = [(r.public_id, r.status, r.error) for r in runs if r.status != RunStatus.SUCCEEDED]
    assert not failed, failed
    for run in runs:
        sim = uploader.used[str(run.session.public_id)]
        results = list(TrialResult.objects.filter(run=run).select_related("mot", "trc"))
        assert sorted(r.trial_id for r in results) == sorted(
            run.session.trials.values_list("pk", flat=True)
        )
        for result in results:
            for stored in (result.mot, result.trc, result.angles_csv):
                with stored.file.open("rb") as f:
                    assert f.read() == expected[sim][stored.original_name], stored.original_name
    assert all(p["status"] == 503 and p["retry_after"] for p in probes), probes
    assert leftovers(rig.tmp) == []
    assert orphaned_files(lab, media_root) == []
