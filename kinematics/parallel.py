"""Work over frames shared between the calling thread and the library's worker threads.

A long task's heavy steps (the angle kernel, the model's placement in the lab) treat every
frame on its own, and their compiled kernels and numpy's ufuncs release the GIL; so the
frames can be cut into ranges that several threads take in turn, and the numbers are the
same as in one call over all frames. :func:`share_frames` does that: the caller takes
ranges itself, and so do helpers on one pool of threads for the whole process.

Why the caller works too, and waits only for helpers that have started: the steps run
inside other threads' jobs (the writers of :mod:`kinematics.outputs` run two at a time), so
the pool's threads may all be busy. A helper still queued when every range is taken is
cancelled, never waited for, so a call ends as soon as its ranges are done, whatever else
the pool is doing, and a step that shares its frames from inside a pool thread cannot
deadlock. On one core, or below two ranges, everything runs on the calling thread.
"""

from __future__ import annotations

import itertools
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor

__all__ = ["THREADS", "share_frames"]


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        return os.cpu_count() or 1


#: Threads that work on one call's frames, the caller's included: one per core, at most 8.
THREADS = max(1, min(_cores(), 8))
_pool: tuple[int, ThreadPoolExecutor] | None = None
_pool_lock = threading.Lock()


def _helpers() -> ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None or _pool[0] != os.getpid():  # a forked process starts its own
            helpers = max(THREADS - 1, 1)
            _pool = (os.getpid(), ThreadPoolExecutor(helpers, thread_name_prefix="frames"))
        return _pool[1]


def share_frames(
    n_frames: int,
    step: int,
    work: Callable[[Iterator[tuple[int, int]]], None],
    *,
    threads: int | None = None,
) -> None:
    """Run ``work`` over consecutive frame ranges on up to ``threads`` threads.

    Parameters
    ----------
    n_frames : int
        Frames ``0:n_frames`` are cut into ranges of ``step`` frames (the last one shorter).
    step : int
        Frames per range.
    work : callable
        Called once on every thread that takes part, with an iterator of the ``(start,
        stop)`` ranges that thread takes; it sets up its own scratch arrays, then loops over
        the iterator. Each range is given to exactly one thread; ``work`` must write only
        its ranges' frames.
    threads : int, optional
        At most this many threads, the caller's included (default :data:`THREADS`).

    Raises
    ------
    Exception
        The first exception a thread's ``work`` raised, the caller's or a helper's (the
        others stop taking ranges).
    """
    ranges = [(lo, min(lo + step, n_frames)) for lo in range(0, n_frames, max(step, 1))]
    wanted = min(THREADS if threads is None else threads, len(ranges))
    if wanted < 2:
        work(iter(ranges))
        return
    taken = iter(ranges)
    lock = threading.Lock()
    failed = threading.Event()
    errors: list[BaseException] = []  # in the order they were raised

    def claim() -> Iterator[tuple[int, int]]:
        while not failed.is_set():
            with lock:
                nxt = next(taken, None)
            if nxt is None:
                return
            yield nxt

    def run() -> None:
        with lock:  # a helper that starts late (every range taken, or a failure) does nothing
            first = None if failed.is_set() else next(taken, None)
        if first is None:
            return
        try:
            work(itertools.chain([first], claim()))
        except BaseException as err:
            with lock:
                errors.append(err)
            failed.set()

    helpers: list[Future[None]] = [_helpers().submit(run) for _ in range(wanted - 1)]
    run()
    # Every range is taken (or a thread failed): a helper not started yet has nothing left to
    # do; one that started finishes the ranges it took.
    for h in helpers:
        if not h.cancel():
            h.result()
    if errors:
        raise errors[0]
