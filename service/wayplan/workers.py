"""The bounded worker pool every transport submits planning to.

Planning never runs on an event loop or a Zenoh callback thread. Kernels release
the GIL, so threads use every core. At most ``workers + queue_length`` jobs are
admitted at once; beyond that ``submit`` raises ``Busy`` immediately instead of
queueing without bound.

Also here, what a serving process sets once for its threads: the warm-up's objects out
of the collector's reach, freed memory kept for the next request, and the GIL handed
to a waiting thread sooner.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import os
import sys
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

from wayplan.errors import Busy
from wayplan.settings import WayplanSettings

T = TypeVar("T")


class WorkerPool:
    def __init__(
        self, workers: int, queue_length: int, name: str = "wayplan", *, nice: int = 0
    ) -> None:
        self.workers = workers
        self.capacity = workers + queue_length
        self._slots = threading.BoundedSemaphore(self.capacity)
        self._executor = ThreadPoolExecutor(
            max_workers=workers,
            thread_name_prefix=name,
            initializer=_lower_priority if nice > 0 else None,
            initargs=(nice,) if nice > 0 else (),
        )
        self._closed = False
        self._in_flight = 0
        self._count_lock = threading.Lock()

    @property
    def in_flight(self) -> int:
        """Jobs admitted and not yet finished: running, or waiting for a worker."""
        return self._in_flight

    @classmethod
    def for_plans(cls, settings: WayplanSettings) -> WorkerPool:
        """The pool every transport submits plans to, its threads at a lower priority."""
        return cls(settings.workers, settings.queue_length, nice=settings.plan_worker_nice)

    @classmethod
    def for_steps(cls, settings: WayplanSettings) -> WorkerPool:
        """The steps' own small pool, so a control loop never queues behind plans."""
        return cls(settings.step_workers, settings.step_queue_length, "step")

    def submit(self, fn: Callable[..., T], /, *args, **kwargs) -> Future[T]:
        """Run ``fn`` on a worker, or raise Busy at once when every slot is taken."""
        if self._closed or not self._slots.acquire(blocking=False):
            raise Busy(
                "the server is at capacity; retry shortly",
                {"capacity": self.capacity, "retry_after_s": 1},
            )
        self._count(+1)
        try:
            future = self._executor.submit(fn, *args, **kwargs)
        except BaseException:
            self._finished()
            raise
        future.add_done_callback(lambda _: self._finished())
        return future

    def _count(self, change: int) -> None:
        with self._count_lock:
            self._in_flight += change

    def _finished(self) -> None:
        self._slots.release()  # first: a new job may be admitted as soon as this one is done
        self._count(-1)

    def shutdown(self, *, wait: bool = True) -> None:
        self._closed = True
        self._executor.shutdown(wait=wait, cancel_futures=True)

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()


def _lower_priority(nice: int) -> None:
    """Raise this worker thread's nice value to ``nice`` (Linux: per thread), so that on
    a busy host the OS runs the event loop and the step workers first. A thread already
    nicer keeps its value; where threads have no nice value of their own, nothing."""
    me = threading.get_native_id()
    with contextlib.suppress(AttributeError, OSError):
        os.setpriority(os.PRIO_PROCESS, me, max(nice, os.getpriority(os.PRIO_PROCESS, me)))


def freeze_warm_objects() -> None:
    """Move every object alive now (after the warm-up: numba's and pydantic's million
    long-lived ones) out of the cycle collector's reach. A full collection walking them
    holds the GIL for 60-70 ms on 2 cores, stalling every thread of a serving process,
    realtime command pacing included; afterwards it walks only what requests made."""
    gc.freeze()


# glibc's mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_GLIBC_ENV = ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_", "GLIBC_TUNABLES")


def keep_freed_memory(mmap_threshold: int = 32 << 20, trim_threshold: int = 128 << 20) -> bool:
    """Keep what a request frees for the next one, instead of returning it to the OS.

    A 1000x1000 plan allocates about 50 MB of short-lived arrays (search buffers, the
    path, the reply). By default glibc gives back on free a chunk above its mmap
    threshold and a heap top above its trim threshold, and the next request faults
    those pages in again: 2,000-4,000 page faults, 4-10 ms of a 35 ms plan. Here
    chunks up to ``mmap_threshold`` (glibc's maximum, 32 MiB) come from the heap, and
    an arena (one per busy thread: plan workers, reply writers) keeps up to
    ``trim_threshold`` free at its top, a 1000x1000 plan's 50-70 MB with room to
    spare. Larger allocations (maps of tens of millions of cells) are still mapped and
    unmapped each time, so what is kept stays bounded. Settings an operator made
    through glibc's environment win; elsewhere than glibc, nothing changes. Returns
    whether the thresholds were set."""
    if not sys.platform.startswith("linux") or any(name in os.environ for name in _GLIBC_ENV):
        return False
    try:
        libc = ctypes.CDLL(None)
        libc.gnu_get_libc_version  # noqa: B018 (glibc, not musl: its mallopt does nothing)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, mmap_threshold)) and bool(
        mallopt(_M_TRIM_THRESHOLD, trim_threshold)
    )


# How long a thread may keep the GIL while another waits for it (Python's default: 5 ms).
SERVING_SWITCH_INTERVAL_S = 0.001


def favour_waiting_threads(interval_s: float = SERVING_SWITCH_INTERVAL_S) -> None:
    """Hand the GIL to a waiting thread after ``interval_s`` instead of Python's 5 ms.

    The event loop gives the GIL up at every socket call and waits for it again after;
    behind workers running Python (validating a large body, building a graph) each wait
    can last the whole interval. With four 200k-node graph plans at once, the slowest
    of about 70 ``/healthz`` probes took 28-91 ms over eight runs at 5 ms (three above
    47 ms), 21-47 ms at 1 ms; single plans and command pacing measured the same either
    way. The compiled kernels run without the GIL, so they do not pay for the switches."""
    sys.setswitchinterval(interval_s)
