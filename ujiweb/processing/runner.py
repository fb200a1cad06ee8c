"""What a worker does with a claimed run: inputs from storage, the kinematics pipeline, results
back to storage and the database.

Stages and the progress they report: reading the inputs (0 to 30 %), computing every task in
one :func:`kinematics.pipeline.process_session` call (so that the session-wide choices, such
as the CMC3/CMC4 mode, are the library's own; 30 to 50 %), writing the library's outputs,
then storing each trial's files and summaries (50 to 95 %, one step per trial). The rows are
written at the end, in one transaction, only while this worker still holds the claim.

Result files go to ``labs/<lab>/runs/<run>/a<attempt>/<trial>/``: a redelivered message
(attempt 2) never reads or overwrites the bytes of a dead attempt. An attempt that ends in
any other way than success removes the files it stored; the files of an attempt whose worker
was killed go when a later attempt succeeds, or when the run is given up. Local files are
staged in a temporary folder removed when the attempt ends (:mod:`ujiweb.processing.scratch`
removes those of killed processes).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from django.conf import settings
from django.db import connection

from kinematics import pipeline
from kinematics.capture import Capture
from kinematics.io import read_untrusted
from ujiweb.labs.models import Lab
from ujiweb.processing import curves, formats, limits, worker
from ujiweb.processing.models import ProcessingRun
from ujiweb.processing.worker import Claim, NewFile, TrialOutput
from ujiweb.studies import files
from ujiweb.studies.models import FileKind, StoredFile, Trial

log = logging.getLogger(__name__)


class RunFailed(Exception):
    """The run cannot succeed for a reason a user can act on (the message says which)."""


class ClaimLost(Exception):
    """Another worker took the run over (this one was presumed dead); stop writing."""


class Lease:
    """Renews a claim's lease from a background thread while the work goes on: a run's here,
    a dataset version's build in :mod:`ujiweb.datasets.tasks`.

    ``renew()`` extends the lease and says whether the claim still holds; ``what`` names the
    work in the log. The main thread calls :meth:`check` between steps; it raises ClaimLost
    once a renewal found the claim gone.
    """

    def __init__(self, renew: Callable[[], bool], *, what: str, until_s: float | None = None):
        self.renew = renew
        self.what = what
        self.interval = settings.UJIWEB_RUN_LEASE_SECONDS / 3.0
        # Past the hard time limit a stuck run must not keep its lease: let it expire.
        self.deadline = time.monotonic() + until_s if until_s is not None else None
        self._stop = threading.Event()
        self._lost = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="run-lease", daemon=True)

    def __enter__(self) -> Lease:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=self.interval + 5)

    def _loop(self) -> None:
        try:
            while not self._stop.wait(self.interval):
                if self.deadline is not None and time.monotonic() > self.deadline:
                    log.error("%s passed its hard time limit", self.what)
                    return
                try:
                    if not self.renew():
                        self._lost.set()
                        return
                except Exception:  # a transient database error: try again next interval
                    log.warning("lease renewal of %s failed", self.what, exc_info=True)
                    # on a new connection: the broken one would fail every later renewal
                    connection.close()
        finally:
            connection.close()  # this thread's own connection

    def check(self) -> None:
        if self._lost.is_set():
            raise ClaimLost(f"{self.what}: claim lost")


@dataclass
class _Progress:
    claim: Claim
    lease: Lease

    def __call__(self, fraction: float, stage: str) -> None:
        self.lease.check()
        if not worker.record_progress(self.claim, fraction, stage):
            raise ClaimLost(f"run {self.claim.run_id}: claim lost")


def execute(claim: Claim) -> None:
    """Compute the claimed run and record its results (see the module docstring).

    Raises KinematicsInputError or RunFailed for bad input (the caller records a failed
    run), ClaimLost when another worker took over, and any other exception as it comes.
    """
    started = time.perf_counter()
    run = ProcessingRun.objects.select_related("session__subject__lab").get(pk=claim.run_id)
    timings: dict[str, float] = {}
    if run.started_at and run.created_at:
        timings["queued_s"] = (run.started_at - run.created_at).total_seconds()

    lab = run.session.subject.lab
    attempt_folder = f"runs/{run.public_id}/a{claim.attempt}"
    until = limits.limits_of(run).hard_s
    with (
        files.staging_dir() as tmp,
        Lease(
            functools.partial(worker.renew_lease, claim), what=f"run {claim.run_id}", until_s=until
        ) as lease,
        _Cleanup(claim, lab, attempt_folder),
    ):
        progress = _Progress(claim, lease)
        captures = _read_inputs(run, tmp / "in", progress)
        timings["read_s"] = time.perf_counter() - started
        task_trials = _trials_of_tasks(run)
        result, written = _compute(run, captures, tmp / "out", progress, timings)

        t = time.perf_counter()
        store = _Store(lab=lab, written=written)
        outputs: list[TrialOutput] = []
        for i, (task, trial) in enumerate(zip(result.tasks, task_trials, strict=True)):
            lease.check()
            outputs.append(_trial_output(task, trial, store, tmp / "out", attempt_folder))
            progress(
                0.5 + 0.45 * (i + 1) / len(task_trials),
                f"Stored {trial.label} ({i + 1} of {len(task_trials)})",
            )
        report = store.put_if("report.json", attempt_folder, FileKind.REPORT)
        model = store.put_if("model.osim", attempt_folder, FileKind.MODEL)
        timings["store_s"] = time.perf_counter() - t
        timings["total_s"] = time.perf_counter() - started
        lease.check()
        if not worker.record_success(
            claim,
            outputs=outputs,
            report=report,
            model=model,
            timings=timings,
            quality=result.report["quality"],  # type: ignore[arg-type]
        ):
            raise ClaimLost(f"run {claim.run_id}: claim lost before the results were recorded")
    _remove_dead_attempts(lab, run, claim.attempt)


def _read_inputs(run: ProcessingRun, directory: Path, progress: _Progress) -> list[Capture]:
    """Fetch every input of the run (checking its SHA-256) and read it: 0 to 30 %.

    The captures come in the order of ``run.inputs``: ref1, ref2, then the tasks.
    """
    stored = {
        str(f.public_id): f
        for f in StoredFile.objects.filter(public_id__in=[i["file"] for i in run.inputs])
    }
    directory.mkdir()
    captures = []
    for k, item in enumerate(run.inputs):
        progress(0.3 * k / len(run.inputs), f"Reading {item['name']}")
        path = _fetch_checked(stored.get(item["file"]), item, directory, k)
        # stored uploads are still someone else's files: C3D ones are read in a bounded child
        captures.append(read_untrusted(path, name=item["name"]))
    return captures


def _trials_of_tasks(run: ProcessingRun) -> list[Trial]:
    """The session's trial of each task input, in the order of the inputs."""
    trials = {str(t.public_id): t for t in run.session.trials.all()}
    found: list[Trial] = []
    for item in run.inputs[2:]:
        trial = trials.get(item["trial"])
        if trial is None:
            raise RunFailed(f"The trial of {item['name']} was removed from the session.")
        found.append(trial)
    return found


def _with_resolved(result: pipeline.SessionResult) -> pipeline.SessionResult:
    """Each task's QC also records the side and CMC3/CMC4 mode the session resolved to
    (``auto`` becomes right or left, measured or interpolate), for the cohort exports."""
    resolved = {"side": result.side, "cmc34": result.report["cmc34"]}
    tasks = tuple(dataclasses.replace(t, qc={**t.qc, "resolved": resolved}) for t in result.tasks)
    return dataclasses.replace(result, tasks=tasks)


def _compute(
    run: ProcessingRun,
    captures: list[Capture],
    out_dir: Path,
    progress: _Progress,
    timings: dict[str, float],
) -> tuple[pipeline.SessionResult, dict[str, Path]]:
    """Every task in one library call (30 to 50 %), then the library's output files.

    Returns the result and the files written to ``out_dir``, by name.
    """
    progress(0.3, f"Computing angles of {len(captures) - 2} task(s)")
    t = time.perf_counter()
    result = pipeline.process_session(
        captures[0],
        captures[1],
        captures[2:],
        run.process_options(),
        input_checksums=run.input_checksums,
    )
    result = _with_resolved(formats.rounded(result))  # the numbers every output carries
    timings["compute_s"] = time.perf_counter() - t

    progress(0.5, "Writing motions, markers and angle tables")
    t = time.perf_counter()
    written = {p.name: p for p in pipeline.write_outputs(result, out_dir)}
    timings["write_s"] = time.perf_counter() - t
    return result, written


@dataclass(frozen=True)
class _Store:
    """Puts a run's files in the storage backend, under the owning lab."""

    lab: Lab
    written: dict[str, Path]  # the library's output files by name

    def put(self, path: Path, folder: str, kind: str) -> NewFile:
        size, sha = files.digest_of(path)
        name = files.put(path, lab=self.lab, folder=folder, name=path.name)
        return NewFile(
            kind=kind,
            storage_name=name,
            original_name=path.name,
            size=size,
            sha256=sha,
            content_type=files.content_type_of(path.name),
        )

    def put_if(self, name: str, folder: str, kind: str) -> NewFile | None:
        """The library's output ``name``, when it wrote one."""
        path = self.written.get(name)
        return self.put(path, folder, kind) if path is not None else None


def _trial_output(
    task: pipeline.TaskResult, trial: Trial, store: _Store, out_dir: Path, attempt_folder: str
) -> TrialOutput:
    """Store one trial's files (the angle archive, CSV, motion, markers) and summarise it."""
    folder = f"{attempt_folder}/{trial.public_id}"
    npz = out_dir / f"{task.name}_angles.npz"
    archive = formats.angle_table_bytes(task)
    npz.write_bytes(archive)
    table = task.angles
    return TrialOutput(
        trial_id=trial.pk,
        name=task.name,
        n_frames=int(table.values.shape[0]),
        rate_hz=float(task.capture.rate_hz),
        first_frame=task.capture.first_frame,
        angles=store.put(npz, folder, FileKind.ANGLES),
        angles_csv=store.put_if(f"{task.name}_angles.csv", folder, FileKind.ANGLES_CSV),
        mot=store.put_if(f"{task.name}.mot", folder, FileKind.MOT),
        trc=store.put_if(f"{task.name}.trc", folder, FileKind.TRC),
        qc=task.qc,  # plain JSON as the library builds it
        summaries=formats.summaries(
            table.names, table.frames, table.values, table.filled, trial.event_frame
        ),
        # From the archive as stored, as a cohort request reading it would compute them.
        curves=curves.archive_curves(archive),
    )


class _Cleanup:
    """Removes the files an attempt stored when it ends by an exception, whichever.

    Unless the results were recorded after all: a connection that drops during the COMMIT
    raises although the server may have committed. When the database cannot say, the files
    stay (a later attempt's success or the run's failure removes them).
    """

    def __init__(self, claim: Claim, lab: Lab, attempt_folder: str):
        self.claim = claim
        self.prefix = f"labs/{lab.public_id}/{attempt_folder}"

    def __enter__(self) -> _Cleanup:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            return
        try:
            if not worker.recorded_success(self.claim):
                files.delete_stored([], [self.prefix])
        except Exception:  # database or storage unreachable: see the class docstring
            log.warning("could not remove the files under %s", self.prefix, exc_info=True)


def remove_run_files(run_id: int) -> None:
    """Every file any attempt of a run stored (the run was given up: no row refers to them)."""
    run = ProcessingRun.objects.select_related("session__subject__lab").filter(pk=run_id).first()
    if run is None:
        return
    prefix = f"labs/{run.session.subject.lab.public_id}/runs/{run.public_id}"
    try:
        files.delete_stored([], [prefix])
    except Exception:
        log.warning("could not remove the files under %s", prefix, exc_info=True)


def _remove_dead_attempts(lab, run: ProcessingRun, attempt: int) -> None:
    """Files of earlier attempts of this run: no row refers to them (their claim was void)."""
    for earlier in range(1, attempt):
        try:
            files.delete_tree(f"labs/{lab.public_id}/runs/{run.public_id}/a{earlier}")
        except Exception:  # cleanup must never fail a run that succeeded
            log.warning(
                "could not remove attempt %s files of run %s", earlier, run.pk, exc_info=True
            )


def _fetch_checked(stored: StoredFile | None, item: dict, directory: Path, k: int) -> Path:
    try:
        return files.fetch_input(stored, item, directory, prefix=f"{k:02d}")
    except files.NotAsUploaded as wrong:
        raise RunFailed(str(wrong)) from None


def worker_name() -> str:
    import os
    import socket

    return f"{socket.gethostname()}:{os.getpid()}"
