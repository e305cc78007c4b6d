"""Where a streaming robot's commands come from: a ``CommandStream`` turns a plan
request that asks for ``commands`` into the planned path, then one Twist per control
tick, then the end of the stream.

``paced_plan_commands`` is the one every transport can give today: one plan call (HTTP
or Zenoh ``plan``) returns the whole command sequence, and the robot replays it at its
times. A service-side stream (``HttpClient.plan_events`` over ``/v1/plan/stream``, or
the Zenoh robot channel's ``cmd_vel``) is another ``CommandStream``: it yields the same
items as they arrive, and the robot's loop does not change.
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


def paced_plan_commands(plan: Callable[[dict[str, Any]], Any], speedup: float) -> CommandStream:
    """A CommandStream over one ``plan`` call (a client's ``plan``): the result's
    ``commands`` replayed at their times, ``speedup`` times real time (0: at once)."""

    def stream(request: dict[str, Any]) -> Iterator[StreamItem]:
        result = plan(request)
        yield Planned(result)
        sequence = result.commands
        status = str(getattr(result.status, "value", result.status))
        if sequence is None or status != "SUCCEEDED":
            # No path, or one the service predicts the robot cannot drive safely.
            yield Ended(status, result.message or "")
            return
        pacer = Pacer(speedup)
        for t, v, w in sequence.commands.array.tolist():
            pacer.wait(t)
            yield Command(t, Twist(v, w))
        yield Ended(sequence.outcome)

    return stream


__all__ = [
    "Command",
    "CommandStream",
    "Ended",
    "Pacer",
    "Planned",
    "StreamItem",
    "paced_plan_commands",
]
