"""The Zenoh transport's work in flight: one :class:`Job` per query or robot request,
and the :class:`JobBook` that admits jobs to the pool and drains them on shutdown."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import zenoh

from wayplan.errors import Busy
from wayplan.workers import WorkerPool

log = logging.getLogger("wayplan.zenoh")

# After the grace period, canceled searches stop within one kernel slice (~ms).
_CANCEL_WAIT_S = 2.0


def ms(since: float) -> float:
    """Milliseconds since ``since`` (a ``time.perf_counter()``), for the log line."""
    return round((time.perf_counter() - since) * 1000.0, 3)


@dataclass(eq=False)
class Job:
    """One unit of work on the pool: a query to answer or a robot request to publish for."""

    key: str
    service: str
    size: int
    query: zenoh.Query | None = None
    payload: zenoh.ZBytes | None = None
    encoding: zenoh.Encoding | None = None
    robot_id: str | None = None
    received: float = field(default_factory=time.perf_counter)
    cancel: threading.Event = field(default_factory=threading.Event)
    future: Future | None = None
    fields: dict[str, Any] = field(default_factory=dict)
    stream: Any = None  # a robot plan request's CommandStream (command_streams.py)


class JobBook:
    """Every job queued or running, so shutdown can wait for them and then cancel them.

    ``on_dropped(job, busy)`` answers a job that never ran (the pool or
    :meth:`drain` dropped it) with the BUSY error.
    """

    def __init__(self, pool: WorkerPool, on_dropped: Callable[[Job, Busy], None]) -> None:
        self.pool = pool
        self.on_dropped = on_dropped
        self._lock = threading.Lock()
        self._idle = threading.Condition(self._lock)
        self._jobs: set[Job] = set()
        self.accepting = False

    def open(self) -> None:
        with self._lock:
            self.accepting = True

    def stop(self) -> None:
        """From now on :meth:`admit` refuses every job with Busy."""
        with self._lock:
            self.accepting = False

    def admit(self, job: Job, run: Callable[[Job], None]) -> None:
        """Queue ``job`` on the pool or raise Busy at once (full pool, or shutting down)."""
        with self._lock:
            if not self.accepting:
                raise Busy("this replica is shutting down", {"retry_after_s": 1})
            job.future = self.pool.submit(run, job)
            self._jobs.add(job)
        job.future.add_done_callback(partial(self._done, job))

    def _done(self, job: Job, future: Future) -> None:
        if future.cancelled():  # never ran: the pool or drain() dropped it
            self.on_dropped(job, Busy("this replica is shutting down", {"retry_after_s": 1}))
        with self._idle:
            self._jobs.discard(job)
            self._idle.notify_all()

    def wait_idle(self, timeout_s: float) -> bool:
        """Wait until no job is queued or running; False on timeout."""
        with self._idle:
            return self._idle.wait_for(lambda: not self._jobs, timeout=timeout_s)

    def drain(self, grace_s: float) -> None:
        """Let the jobs finish within ``grace_s``, then cancel what is left and wait for it."""
        self.wait_idle(max(0.0, grace_s))
        with self._lock:
            leftover = list(self._jobs)
        if leftover:
            log.warning("zenoh shutdown: canceling %d job(s) after %.1f s", len(leftover), grace_s)
            for job in leftover:
                job.cancel.set()  # a running search stops at its next slice
                if job.future is not None:
                    job.future.cancel()  # a queued one never starts; _done answers BUSY
            self.wait_idle(_CANCEL_WAIT_S)
