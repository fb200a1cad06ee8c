"""Frames shared between threads: every range done once, on several threads, errors raised."""

from __future__ import annotations

import threading
import time

import pytest

from kinematics import parallel


def _record(ranges, done, lock):
    for lo, hi in ranges:
        with lock:
            done.append((lo, hi, threading.get_ident()))


def test_every_range_is_given_to_exactly_one_thread():
    done: list[tuple[int, int, int]] = []
    lock = threading.Lock()
    parallel.share_frames(1000, 64, lambda r: _record(r, done, lock), threads=4)
    got = sorted((lo, hi) for lo, hi, _ in done)
    assert got == [(lo, min(lo + 64, 1000)) for lo in range(0, 1000, 64)]


def test_a_helper_thread_takes_ranges_while_the_caller_waits_for_it():
    # The caller's first range holds until a helper has taken one: both threads take part.
    helper_took = threading.Event()
    caller = threading.get_ident()
    threads: set[int] = set()
    lock = threading.Lock()

    def work(ranges):
        for _ in ranges:
            me = threading.get_ident()
            with lock:
                threads.add(me)
            if me == caller:
                assert helper_took.wait(timeout=60)  # a bound only: the helper starts at once
            else:
                helper_took.set()

    parallel.share_frames(8, 1, work, threads=2)
    assert caller in threads and len(threads) == 2


def test_one_thread_runs_everything_on_the_caller():
    done: list[tuple[int, int, int]] = []
    lock = threading.Lock()
    parallel.share_frames(100, 10, lambda r: _record(r, done, lock), threads=1)
    assert {t for *_, t in done} == {threading.get_ident()}
    assert len(done) == 10


def test_no_frames_call_the_work_with_nothing_to_do():
    done: list[tuple[int, int, int]] = []
    parallel.share_frames(0, 10, lambda r: _record(r, done, threading.Lock()), threads=4)
    assert done == []


def test_an_error_in_a_range_reaches_the_caller():
    def work(ranges):
        for lo, _ in ranges:
            if lo == 30:
                raise ValueError("range at 30")

    with pytest.raises(ValueError, match="range at 30"):
        parallel.share_frames(100, 10, work, threads=2)


def test_an_error_on_a_helper_thread_reaches_the_caller():
    caller = threading.get_ident()

    def work(ranges):
        for _ in ranges:
            if threading.get_ident() != caller:
                raise ValueError("on a helper")
            time.sleep(0.01)  # leaves ranges for the helper to take

    with pytest.raises(ValueError, match="on a helper"):
        parallel.share_frames(100, 10, work, threads=2)


def test_the_first_error_raised_is_the_one_the_caller_gets():
    caller = threading.get_ident()
    helper_failed = threading.Event()

    def work(ranges):
        for _ in ranges:
            if threading.get_ident() != caller:
                helper_failed.set()
                raise ValueError("first, on a helper")
            helper_failed.wait(timeout=10)
            raise KeyError("later, on the caller")

    with pytest.raises(ValueError, match="first, on a helper"):
        parallel.share_frames(100, 10, work, threads=2)


def test_calls_from_busy_pool_threads_finish_without_their_helpers():
    # Every helper thread busy with a call of its own (the writers do that): each call still
    # finishes on its own thread, never waiting for a helper that has not started.
    n_calls = parallel.THREADS + 2
    totals = [0] * n_calls

    def call(k: int) -> None:
        def work(ranges):
            for lo, hi in ranges:
                totals[k] += hi - lo

        parallel.share_frames(5000, 7, work, threads=parallel.THREADS + 1)

    # Submitted to the frames pool itself: its threads are all busy with these calls, so a
    # call that waited for a helper not started yet would never end.
    pool = parallel._helpers()
    for future in [pool.submit(call, k) for k in range(n_calls)]:
        future.result(timeout=120)
    assert totals == [5000] * n_calls
