"""Plan streams, whatever carries them: a plan's events in order, its commands paced.

:func:`plan_events` runs one plan on the plan worker pool and yields what a robot
needs, as :class:`StreamEvent` items:

``accepted``
    :class:`Accepted`: the request decoded and its planner and options are valid.
``progress``
    :class:`Progress` while the search runs, at most every ``progress_interval_s``.
``path``
    the :class:`PlanResult` (any status), its ``commands.commands`` left empty since
    they follow one by one; the predicted trajectory stays.
``command``
    one :class:`TimedTwist` per control tick, only when the plan SUCCEEDED: a robot
    never gets commands the service predicts would collide or not arrive. With
    ``commands.realtime`` each is sent at its own ``t`` after the first (an absolute
    schedule, so delays do not add up), otherwise as fast as the consumer takes them.
``done``
    :class:`StreamDone`: the plan's status, the commands sent and over how long.
``error``
    :class:`ErrorReply` instead of what would have followed, when the request
    cannot run after all (an unknown builtin map, a map too large, ...).

A request that fails before ``accepted`` (malformed, unknown planner, bad options,
every worker busy) raises its :class:`RequestError` from the first ``anext`` instead,
so a transport can still answer it as a plain error.

Only the plan holds a worker: pacing runs on the event loop (``asyncio.sleep``). The
consumer stops a stream by closing the generator or cancelling its task; ``cancel``
is then set, so a search still running stops at its next slice and frees its worker.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections.abc import AsyncIterator, Callable
from concurrent.futures import CancelledError, Future
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from pydantic import BaseModel

from wayplan.engine import Engine
from wayplan.errors import Busy, ErrorCode, PlanStatus, RequestError
from wayplan.models import (
    CommandSequence,
    ErrorReply,
    PlanRequest,
    PlanResult,
    StreamDone,
    TimedTwist,
    Vector3,
)
from wayplan.planners import registry
from wayplan.transports import codec
from wayplan.transports.zenoh.protocol import Accepted, Progress
from wayplan.wire import on_pose_grid
from wayplan.workers import WorkerPool

log = logging.getLogger("wayplan.streams")

ACCEPTED = "accepted"
PROGRESS = "progress"
PATH = "path"
COMMAND = "command"
DONE = "done"
ERROR = "error"
EVENTS = (ACCEPTED, PROGRESS, PATH, COMMAND, DONE, ERROR)

PROGRESS_INTERVAL_S = 0.1
# Unpaced commands give the event loop a turn this often, so a long sequence sent as
# fast as possible never holds up other requests for its whole length.
_YIELD_EVERY = 64


@dataclass(frozen=True, slots=True)
class StreamEvent:
    """One event: its name, its model and, when it was made on a worker (the path,
    whose JSON may be large), its encoded body."""

    name: str
    model: BaseModel
    body: bytes | None = field(default=None, repr=False)

    def encoded(self) -> bytes:
        """The model's JSON, as every transport encodes it (:mod:`codec`)."""
        return self.body if self.body is not None else codec.encode(self.model)


def checked_plan(body: bytes | PlanRequest, request_id: str) -> PlanRequest:
    """The plan request in ``body`` with an id (its own, else ``request_id``), its
    planner and options checked: what must hold before a stream says ``accepted``."""
    request = body if isinstance(body, PlanRequest) else codec.decode(PlanRequest, body)
    if request.request_id is None:
        request = request.model_copy(update={"request_id": request_id})
    registry.get(request.planner).parse_options(request.options)
    return request


def progress_reporter(
    emit: Callable[[Progress], None],
    request_id: str,
    replica: str,
    received: float,
    interval_s: float = PROGRESS_INTERVAL_S,
) -> Callable[[int], None]:
    """The engine's ``on_progress`` hook: a :class:`Progress` to ``emit`` at most every
    ``interval_s``; ``received`` (``time.perf_counter()``) is when the request arrived."""
    last = time.perf_counter()

    def report(expanded: int) -> None:
        nonlocal last
        now = time.perf_counter()
        if now - last < interval_s:
            return
        last = now
        elapsed_ms = round((now - received) * 1000.0, 3)
        progress = Progress(
            request_id=request_id, replica=replica, expanded=expanded, elapsed_ms=elapsed_ms
        )
        emit(progress)

    return report


def commands_to_send(result: PlanResult) -> np.ndarray:
    """``[t, linear.x, angular.z] x N`` a stream sends for ``result``, on the wire's
    1 µm grid (so they read the same as the plan reply's): none unless it SUCCEEDED."""
    if result.status is not PlanStatus.SUCCEEDED or result.commands is None:
        return np.empty((0, 3))
    return on_pose_grid(result.commands.commands_array)


def without_commands(result: PlanResult) -> PlanResult:
    """``result`` with ``commands.commands`` empty (the rest of the sequence kept)."""
    sequence = result.commands
    if sequence is None:
        return result
    rest = sequence.model_dump(exclude={"commands", "trajectory", "collision"})
    empty = CommandSequence.from_arrays(
        np.empty((0, 3)), sequence.trajectory_array, collision=sequence.collision, **rest
    )
    return result.model_copy(update={"commands": empty})


def _twist(t: float, linear: float, angular: float) -> TimedTwist:
    return TimedTwist.model_construct(
        t=t,
        linear=Vector3.model_construct(x=linear, y=0.0, z=0.0),
        angular=Vector3.model_construct(x=0.0, y=0.0, z=angular),
    )


async def paced(rows: np.ndarray, *, realtime: bool) -> AsyncIterator[TimedTwist]:
    """``rows`` (``[t, v, w] x N``) as TimedTwists: with ``realtime``, each when the loop
    clock reaches ``start + t - t0`` (``start``: when the first one went, ``t0`` its
    ``t``), so a late one never delays the next; otherwise at once."""
    loop = asyncio.get_running_loop()
    start, t0 = loop.time(), float(rows[0, 0]) if len(rows) else 0.0
    for k, (t, linear, angular) in enumerate(rows.tolist()):
        if realtime:
            delay = start + (t - t0) - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
        elif k % _YIELD_EVERY == _YIELD_EVERY - 1:
            await asyncio.sleep(0)
        yield _twist(t, linear, angular)


class _Planned(NamedTuple):
    request: PlanRequest
    result: PlanResult
    path: StreamEvent


_FINISHED = object()


async def plan_events(
    body: bytes | PlanRequest,
    *,
    engine: Engine,
    pool: WorkerPool,
    replica: str,
    request_id: str,
    cancel: threading.Event,
    notes: dict[str, Any] | None = None,
    received: float | None = None,
    progress_interval_s: float = PROGRESS_INTERVAL_S,
) -> AsyncIterator[StreamEvent]:
    """The events of one plan stream (the module's docstring lists them), for a
    request as bytes (decoded on the worker) or a model. ``notes`` receives the
    facts for the caller's log line; ``received`` is when the request arrived
    (``time.perf_counter()``; default now), for the progress events' ``elapsed_ms``."""
    loop = asyncio.get_running_loop()
    received = time.perf_counter() if received is None else received
    events: asyncio.Queue[Any] = asyncio.Queue()
    noted = notes if notes is not None else {}

    def emit(item: Any) -> None:
        # From the worker; once the loop is gone, nobody is listening.
        with contextlib.suppress(RuntimeError):
            loop.call_soon_threadsafe(events.put_nowait, item)

    def job(cancel: threading.Event) -> _Planned:
        request = checked_plan(body, request_id)
        rid = request.request_id
        assert rid is not None
        noted["planner"] = request.planner
        accepted = Accepted(request_id=rid, replica=replica, planner=request.planner)
        emit(StreamEvent(ACCEPTED, accepted))
        report = progress_reporter(
            lambda progress: emit(StreamEvent(PROGRESS, progress)),
            rid,
            replica,
            received,
            progress_interval_s,
        )
        result = engine.plan(request, cancel=cancel, on_progress=report, notes=noted)
        noted["planning_time_ms"] = round(result.planning_time_ms, 3)
        path = without_commands(result)
        # Encoded here, on the worker: a long path's JSON is large.
        return _Planned(request, result, StreamEvent(PATH, path, codec.encode(path)))

    future: Future[_Planned] = pool.submit(job, cancel)  # Busy at once when the pool is full
    future.add_done_callback(lambda _: emit(_FINISHED))
    accepted, finished, sent = False, False, 0
    try:
        while (item := await events.get()) is not _FINISHED:
            accepted = accepted or item.name == ACCEPTED
            yield item
        try:
            request, result, path = future.result()
        except CancelledError:  # the pool shut down before the job ran
            raise Busy("the service stopped before the plan ran; retry shortly") from None
        noted["status"] = result.status.value
        yield path
        rows = commands_to_send(result)
        first = last = 0.0
        if len(rows):
            assert request.commands is not None
            realtime = request.commands.realtime
            async with contextlib.aclosing(paced(rows, realtime=realtime)) as ticks:
                async for command in ticks:
                    last = time.monotonic()
                    first = last if sent == 0 else first
                    yield StreamEvent(COMMAND, command)
                    sent += 1
        finished = True
        done = StreamDone(
            status=result.status.value,
            commands_sent=sent,
            duration_s=last - first,
            message=result.message,
            request_id=result.request_id,
        )
        yield StreamEvent(DONE, done)
    except RequestError as exc:
        if not accepted:
            raise
        finished = True
        noted.update(status=exc.code.value, error=exc.message[:200])
        yield StreamEvent(ERROR, ErrorReply.model_validate(codec.error_body(exc)))
    except Exception as exc:
        if not accepted:
            raise
        finished = True
        log.exception("plan stream %s failed", request_id)
        noted["status"] = ErrorCode.INTERNAL.value
        yield StreamEvent(ERROR, ErrorReply.model_validate(codec.error_body(exc)))
    finally:
        cancel.set()  # a search still running stops at its next slice
        noted["commands_sent"] = sent
        if accepted and not finished:  # closed early: the client went away
            noted["stream"] = "CLOSED_EARLY"
