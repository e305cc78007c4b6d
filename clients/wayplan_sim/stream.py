"""Where a streaming robot's commands come from: a ``CommandStream`` turns a plan
request that asks for ``commands`` into the planned path, then one Twist per control
tick, then the end of the stream.

``service_stream`` is the service's own stream (``HttpClient.plan_events`` over
``/v1/plan/stream``, or the Zenoh robot channel's ``cmd_vel`` through
``ZenohClient.drive``): the same items as they arrive, whichever the transport, so the
robot's loop does not change.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from wayplan.kinematics import Twist


@dataclass(frozen=True, slots=True)
class Planned:
    """The plan the commands drive: the PlanResult (its ``path``, its ``status``)."""

    result: Any


@dataclass(frozen=True, slots=True)
class Command:
    """One control tick's command, to hold from ``t`` (s since the first command)."""

    t: float
    twist: Twist


@dataclass(frozen=True, slots=True)
class Ended:
    """The stream is over: ``status`` says how (the plan's commands' outcome, such as
    REACHED or COLLISION_PREDICTED, or the plan's failure status)."""

    status: str
    message: str = ""


StreamItem = Planned | Command | Ended
CommandStream = Callable[[dict[str, Any]], Iterator[StreamItem]]


class Pacer:
    """Sleeps until each tick's time, ``speedup`` times faster than real time (0: no
    sleeping). The clock starts at the first ``wait``."""

    def __init__(self, speedup: float) -> None:
        self.speedup = speedup
        self._origin: float | None = None

    def wait(self, t: float) -> None:
        now = time.monotonic()
        if self._origin is None:
            self._origin = now - (t / self.speedup if self.speedup > 0 else 0.0)
        if self.speedup > 0:
            delay = self._origin + t / self.speedup - now
            if delay > 0:
                time.sleep(delay)


def _streamed_request(request: dict[str, Any], realtime: bool) -> dict[str, Any]:
    commands = dict(request.get("commands") or {})
    commands["realtime"] = realtime
    return {**request, "commands": commands}


def _ended(status: str, message: str) -> Ended:
    # The service drives only a plan whose rollout reached the goal (SUCCEEDED).
    return Ended("REACHED" if status == "SUCCEEDED" else status, message)


def http_item(item: Any) -> StreamItem | None:
    """An item of ``HttpClient.plan_events`` as a stream item (None: accepted, progress)."""
    from wayplan.models import PlanResult, StreamDone, TimedTwist

    if isinstance(item, PlanResult):
        return Planned(item)
    if isinstance(item, TimedTwist):
        return Command(item.t, Twist(item.linear.x, item.angular.z))
    if isinstance(item, StreamDone):
        return _ended(item.status, item.message)
    return None


def zenoh_item(item: Any) -> StreamItem | None:
    """An item of ``ZenohClient.drive`` as a stream item (None: the ACCEPTED status)."""
    from wayplan.models import PlanResult
    from wayplan.transports.zenoh.protocol import STATUS_ACCEPTED, RobotStatus
    from wayplan_client.zenoh_drive import StreamCommand

    if isinstance(item, PlanResult):
        return Planned(item)
    if isinstance(item, StreamCommand):
        return Command(item.t or 0.0, Twist(item.linear, item.angular))
    if isinstance(item, RobotStatus) and item.status != STATUS_ACCEPTED:
        return _ended(item.status, item.message)
    return None


def service_stream(
    events: Callable[[dict[str, Any]], Iterator[Any]],
    to_item: Callable[[Any], StreamItem | None],
    speedup: float,
) -> CommandStream:
    """A CommandStream over a service-side stream, ``events(request)`` (items turned
    into stream items by ``to_item``: ``http_item`` or ``zenoh_item``). At ``speedup``
    1 the service paces the commands (``commands.realtime``); otherwise it sends them at
    once and they are replayed here at their times, ``speedup`` times real time (0: at
    once)."""
    realtime = speedup == 1.0

    def stream(request: dict[str, Any]) -> Iterator[StreamItem]:
        pacer = None if realtime else Pacer(speedup)
        items = events(_streamed_request(request, realtime))
        try:
            for raw in items:
                item = to_item(raw)
                if isinstance(item, Command) and pacer is not None:
                    pacer.wait(item.t)
                if item is not None:
                    yield item
                if isinstance(item, Ended):
                    return
        finally:
            close = getattr(items, "close", None)
            if close is not None:
                close()  # early: the service stops the stream

    return stream


__all__ = [
    "Command",
    "CommandStream",
    "Ended",
    "Pacer",
    "Planned",
    "StreamItem",
    "http_item",
    "service_stream",
    "zenoh_item",
]
