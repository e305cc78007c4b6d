"""The worker pools: plan workers run at the configured nice value (never below the
process's own), step workers and the caller's thread keep theirs. Linux, where a nice
value belongs to a thread. And what a serving process does with its warm-up's objects."""

from __future__ import annotations

import gc
import os
import threading
import time

from wayplan.settings import WayplanSettings
from wayplan.workers import WorkerPool, freeze_warm_objects


def thread_nice() -> int:
    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())


def test_plan_workers_are_niced_and_step_workers_are_not() -> None:
    base = thread_nice()
    settings = WayplanSettings(zenoh_enabled=False, workers=1, plan_worker_nice=7)
    with WorkerPool.for_plans(settings) as plans, WorkerPool.for_steps(settings) as steps:
        assert plans.submit(thread_nice).result(timeout=10) == max(base, 7)
        assert steps.submit(thread_nice).result(timeout=10) == base
    assert thread_nice() == base  # the caller's thread is untouched


def test_a_nice_of_zero_leaves_the_workers_alone() -> None:
    base = thread_nice()
    with WorkerPool(1, 0, nice=0) as pool:
        assert pool.submit(thread_nice).result(timeout=10) == base


def test_in_flight_counts_running_and_queued_jobs_until_they_finish() -> None:
    gate = threading.Event()
    with WorkerPool(1, 1, nice=0) as pool:
        assert pool.in_flight == 0
        running, queued = pool.submit(gate.wait, 10), pool.submit(gate.wait, 10)
        assert pool.in_flight == 2
        gate.set()
        assert running.result(timeout=10) and queued.result(timeout=10)
        # The count drops in a done callback, after the result is set: wait for it.
        deadline = time.monotonic() + 5
        while pool.in_flight and time.monotonic() < deadline:
            time.sleep(0.001)
        assert pool.in_flight == 0


def test_frozen_warm_objects_are_out_of_the_collectors_reach() -> None:
    warm: list = []
    warm.append(warm)  # a cycle: only the collector would ever walk it
    try:
        freeze_warm_objects()
        assert gc.get_freeze_count() > 0
        assert not any(o is warm for o in gc.get_objects())  # no generation holds it
        later: list = []
        later.append(later)
        assert any(o is later for o in gc.get_objects())  # what comes after is collected
    finally:
        gc.unfreeze()  # this test process keeps collecting everything
