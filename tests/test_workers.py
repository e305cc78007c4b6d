"""The worker pools: plan workers run at the configured nice value (never below the
process's own), step workers and the caller's thread keep theirs. Linux, where a nice
value belongs to a thread. And what a serving process does with its warm-up's objects
and with the memory a request frees."""

from __future__ import annotations

import gc
import os
import threading
import time

from wayplan.settings import WayplanSettings
from wayplan.workers import (
    SERVING_SWITCH_INTERVAL_S,
    WorkerPool,
    favour_waiting_threads,
    freeze_warm_objects,
)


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


_FAULTS = """
import resource, sys, threading
import numpy as np
from wayplan.workers import keep_freed_memory
kept = keep_freed_memory() if sys.argv[1] == "keep" else False
from wayplan.engine import Engine
from wayplan.models import PlanRequest
from wayplan.settings import WayplanSettings
n = 1000  # a wall on every 4th row, gaps at alternate ends: a 250k-cell path
cost = np.zeros((n, n), np.uint8)
for k, y in enumerate(range(2, n, 4)):
    cost[y, :] = 254
    cost[y, n - 1 if k % 2 == 0 else 0] = 0
request = PlanRequest.model_validate({
    "map": {"kind": "costmap", "width": n, "height": n, "resolution": 0.05,
            "data": cost.ravel().tolist()},
    "start": {"cell": [0, 0]}, "goal": {"cell": [0, n - 1]}, "path_encoding": "base64",
})
engine = Engine(WayplanSettings(zenoh_enabled=False))
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
def plans():
    for _ in range(3):
        engine.plan(request)
    before = faults()
    for _ in range(5):
        assert engine.plan(request).status.value == "SUCCEEDED"
    out.append((faults() - before) // 5)
out = []
worker = threading.Thread(target=plans)  # as a plan worker does, in its own arena
worker.start()
worker.join()
print(kept, out[0])
"""


def _faults_per_plan(mode: str, **env: str) -> tuple[bool, int]:
    import subprocess
    import sys

    run_env = {k: v for k, v in os.environ.items() if not k.startswith(("MALLOC_", "GLIBC_"))}
    done = subprocess.run(
        [sys.executable, "-c", _FAULTS, mode],
        env={**run_env, **env},
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    kept, faults = done.stdout.split()
    return kept == "True", int(faults)


def test_a_serving_process_keeps_freed_memory_for_the_next_request() -> None:
    """Counted by the kernel, on a 1000x1000 plan with a 250k-cell path: by default each
    plan faults in again the pages of the one before; kept, they are reused."""
    kept, faults = _faults_per_plan("keep")
    _, default_faults = _faults_per_plan("default")
    assert kept
    assert default_faults > 1000, default_faults
    assert faults < default_faults / 10, (faults, default_faults)


def test_the_operators_glibc_settings_win() -> None:
    kept, _ = _faults_per_plan("keep", MALLOC_TRIM_THRESHOLD_="131072")
    assert not kept


def test_a_serving_process_hands_the_gil_over_sooner() -> None:
    import sys

    before = sys.getswitchinterval()
    try:
        favour_waiting_threads()
        assert sys.getswitchinterval() == SERVING_SWITCH_INTERVAL_S < before
    finally:
        sys.setswitchinterval(before)  # this test process keeps Python's default
