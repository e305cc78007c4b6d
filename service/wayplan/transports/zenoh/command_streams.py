"""Robot command streams: one robot-channel request's life, and the one thread that
paces every stream's ``cmd_vel``.

A plan worker decodes the request, plans and publishes the path, then hands the
commands to the :class:`CommandScheduler` and is free again: pacing holds no worker.
The scheduler keeps a heap of next-due times, each on the stream's absolute schedule
``t0 + t_k`` (``t_k = k / rate_hz``, the command's own time), so a late wake-up never
shifts the commands after it. ``t0`` is on a grid of :data:`TICK_S`, so the streams due
in the same tick are fired in one pass of the thread. A stream that is not ``realtime``
goes out as fast as possible, in batches, so it cannot hold the other streams back.

Every publication of a :class:`CommandStream` (its statuses, path, commands) happens
under the stream's lock and only while it is not done; ending it (a newer request,
a stop, a lost heartbeat, shutdown) publishes the final status under the same lock.
So nothing of a stream follows its final status. No Zenoh here: the transport hands
in a :class:`StreamOutput`.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import threading
import time
from enum import Enum
from typing import Any, Protocol

import numpy as np

from wayplan.errors import ErrorCode, PlanStatus, StreamStop
from wayplan.transports.zenoh.protocol import STATUS_ACCEPTED

log = logging.getLogger("wayplan.zenoh")

# A stream that is not realtime sends this many commands per turn of the scheduler.
BATCH = 256
# Streams start on a grid of this period. At a rate whose period is a whole number of
# ticks (20 Hz: 10), every due time of a stream is then on the grid, and the streams due
# in the same tick are fired in one pass: the scheduler wakes once per tick at most, not
# once per command (200 streams at 20 Hz: 200 wake-ups a second, not 4,000), and Zenoh
# sends the commands of a pass to one robot process in one batch. Starting up to a tick
# late shifts a stream's schedule, not its period; no command is fired before its time.
TICK_S = 0.005
_RANKS = itertools.count()  # streams in the order they began
# Why a stream ended, for the final status's message.
_STOP_MESSAGES = {
    StreamStop.SUPERSEDED: "a newer request for this robot took over",
    StreamStop.STOPPED: "stopped by a message on the robot's stop key",
    StreamStop.HEARTBEAT_LOST: "no heartbeat from the robot within heartbeat_timeout_s",
    PlanStatus.CANCELED: "the replica is shutting down",
}
# The reasons that publish a zero Twist first: the robot must not keep driving. A
# superseded stream publishes none, since the newer stream commands the robot next.
_ZERO_ON = frozenset({StreamStop.STOPPED, StreamStop.HEARTBEAT_LOST, PlanStatus.CANCELED})


class StreamOutput(Protocol):
    """What a stream publishes through (the Zenoh transport implements it)."""

    def status(self, stream: CommandStream, status: str, message: str, **extra: Any) -> None:
        """A ``RobotStatus`` on the robot's status key (``extra``: details,
        commands_sent, duration_s)."""

    def path(self, stream: CommandStream, body: bytes) -> None:
        """The encoded ``PlanResult`` on the robot's path key."""

    def open_commands(self, stream: CommandStream) -> Any:
        """Ready the stream's cmd_vel channel (kept in ``stream.channel``)."""

    def command(self, stream: CommandStream, seq: int, t: float, v: float, w: float) -> None:
        """One Twist on the robot's cmd_vel key, through ``stream.channel``."""

    def close_commands(self, stream: CommandStream) -> None:
        """The stream is done with its cmd_vel channel."""

    def zero(self, robot_id: str, request_id: str | None = None) -> None:
        """A zero Twist on the robot's cmd_vel key (``request_id``: the stream it ends)."""


def on_tick(t: float) -> float:
    """The first tick of the grid at or after ``t`` (monotonic seconds)."""
    return math.ceil(t / TICK_S) * TICK_S


class Phase(Enum):
    PLANNING = "planning"  # queued or on a plan worker
    STREAMING = "streaming"  # the scheduler paces its commands
    DONE = "done"  # its final status is out: it publishes nothing more


class CommandStream:
    """One robot-channel plan request, from its arrival to its final status.

    ``cancel`` is the plan job's cancel event: ending the stream while it plans stops
    the search at its next slice. ``request_id`` is known once the worker decoded the
    request; a stream ended before that publishes its final status then.
    """

    def __init__(self, robot_id: str, output: StreamOutput, book: StreamBook) -> None:
        self.robot_id = robot_id
        self.rank = next(_RANKS)  # its place among the streams fired in the same tick
        self.request_id: str | None = None
        self.cancel = threading.Event()
        self.phase = Phase.PLANNING
        self._output = output
        self._book = book
        self._lock = threading.Lock()
        self._stop_reason: str | None = None
        self._stop_message = ""
        self._asks_commands = False
        self.realtime = False
        self.heartbeat_timeout_s: float | None = None
        self.last_heartbeat = time.monotonic()  # the request's arrival counts as one
        # Set when streaming starts:
        self._commands = np.zeros((0, 3))
        self._t0 = 0.0
        self._next = 0
        self._final_status = ""
        self._final_message = ""
        self._first_sent: float | None = None
        self._last_sent: float | None = None
        self.channel: Any = None  # the output's per-stream cmd_vel channel

    # --------------------------------------------------------- the worker

    def open(
        self,
        request_id: str,
        *,
        asks_commands: bool,
        realtime: bool,
        heartbeat_timeout_s: float | None,
    ) -> bool:
        """The worker decoded the request: ACCEPTED goes out, and True: plan it. False:
        the stream ended while it was queued (its final status is out now)."""
        with self._lock:
            self.request_id = request_id
            self._asks_commands = asks_commands
            self.realtime = realtime
            self.heartbeat_timeout_s = heartbeat_timeout_s
            if self._stop_reason is not None:
                self._finish(self._stop_reason, self._stop_message)
                return False
            self._output.status(self, STATUS_ACCEPTED, "")
            return True

    def publish_path(self, body: bytes) -> bool:
        """The plan's result on the path key, unless the stream ended; False if it did."""
        with self._lock:
            if self.phase is not Phase.PLANNING:
                return False
            self._output.path(self, body)
            return True

    def fail(self, request_id: str | None, status: str, message: str, details: Any) -> None:
        """The request failed (an error code): that is its final status, unless the
        stream had already ended (then the reason it ended is)."""
        with self._lock:
            if self.phase is Phase.DONE:
                return
            if self.request_id is None:
                self.request_id = request_id
            if self._stop_reason is not None:
                self._finish(self._stop_reason, self._stop_message)
            else:
                self._finish(status, message, details=details)

    def finish_plan(self, status: str, message: str) -> None:
        """A request without commands to stream: the plan's status is the final one."""
        with self._lock:
            if self.phase is Phase.PLANNING:
                self._finish(status, message)

    def start_streaming(
        self, commands: np.ndarray, *, final_status: str, final_message: str
    ) -> float | None:
        """Streaming begins now; returns when the scheduler should first fire it: now
        (None: the stream ended meanwhile). A heartbeat lost while it planned ends it
        at that first firing."""
        with self._lock:
            if self.phase is not Phase.PLANNING:
                return None
            self.phase = Phase.STREAMING
            self._commands = commands
            self.channel = self._output.open_commands(self)
            self._final_status, self._final_message = final_status, final_message
            self._t0 = on_tick(time.monotonic())
            return self._t0

    # ------------------------------------------------------ the scheduler

    def fire(self, now: float) -> float | None:
        """Publish what is due at ``now``; returns the next due time, or None when the
        stream is done (every command sent, or its heartbeat lost)."""
        with self._lock:
            if self.phase is not Phase.STREAMING:
                return None
            timeout = self.heartbeat_timeout_s
            if timeout is not None and now - self.last_heartbeat > timeout:
                self._output.zero(self.robot_id, self.request_id)
                self._finish(StreamStop.HEARTBEAT_LOST, _STOP_MESSAGES[StreamStop.HEARTBEAT_LOST])
                return None
            commands, n = self._commands, len(self._commands)
            if self.realtime:
                # Everything due by now (one, unless the scheduler was late).
                while self._next < n and self._t0 + commands[self._next, 0] <= now:
                    self._send(now)
            else:
                for _ in range(min(BATCH, n - self._next)):
                    self._send(now)
            if self._next >= n:
                self._finish(self._final_status, self._final_message)
                return None
            due = self._t0 + float(commands[self._next, 0]) if self.realtime else now
            if timeout is not None:
                # Wake for the watchdog too; a heartbeat meanwhile just moves it on.
                due = min(due, self.last_heartbeat + timeout + 1e-4)
            return due

    @property
    def lossless(self) -> bool:
        """A stream sent as fast as possible: its messages wait for a slow receiver
        rather than being dropped (it has its own scheduler, so it delays no other)."""
        return self._asks_commands and not self.realtime

    def _send(self, now: float) -> None:
        k = self._next
        t, v, w = self._commands[k]
        self._output.command(self, k, float(t), float(v), float(w))
        self._next = k + 1
        if self._first_sent is None:
            self._first_sent = now
        self._last_sent = now

    # ---------------------------------------------------------- ending it

    def heartbeat(self, now: float) -> None:
        self.last_heartbeat = now  # one float store: no lock needed

    def end(self, reason: str) -> bool:
        """End the stream early (a newer request, a stop, shutdown): the zero Twist (if
        the reason calls for one) goes out now, the search is canceled, and the final
        status goes out now if the request id is known (else when the worker has
        decoded it). False if it had ended already."""
        with self._lock:
            if self.phase is Phase.DONE or self._stop_reason is not None:
                return False
            if reason in _ZERO_ON:
                self._output.zero(self.robot_id, self.request_id)
            self._stop_reason, self._stop_message = reason, _STOP_MESSAGES[reason]
            self.cancel.set()
            if self.request_id is not None:
                self._finish(reason, self._stop_message)
            return True

    def abort(self) -> None:
        """A bug while streaming: a zero Twist and INTERNAL, so the robot stops."""
        with self._lock:
            if self.phase is not Phase.DONE:
                self._output.zero(self.robot_id, self.request_id)
                self._finish(ErrorCode.INTERNAL.value, "internal error")

    def _finish(self, status: str, message: str, **extra: Any) -> None:
        """The final status (under the lock): nothing of this stream is published after it."""
        if self._asks_commands:
            extra.update(commands_sent=self._next, duration_s=self.duration_s)
        self._output.status(self, str(status), message, **extra)
        if self.channel is not None:
            self._output.close_commands(self)
            self.channel = None
        self.phase = Phase.DONE
        self.cancel.set()
        self._book.release(self)

    @property
    def commands_sent(self) -> int:
        return self._next

    @property
    def duration_s(self) -> float:
        if self._first_sent is None or self._last_sent is None:
            return 0.0
        return round(self._last_sent - self._first_sent, 6)


class StreamBook:
    """Each robot's current stream on this replica: a newer request supersedes it, a
    stop ends it, a heartbeat feeds its watchdog."""

    def __init__(self, output: StreamOutput) -> None:
        self._output = output
        self._lock = threading.Lock()
        self._current: dict[str, CommandStream] = {}

    def begin(self, robot_id: str) -> CommandStream:
        """A new request for ``robot_id``: its stream, which supersedes the one before."""
        stream = CommandStream(robot_id, self._output, self)
        with self._lock:
            old = self._current.get(robot_id)
            self._current[robot_id] = stream
        if old is not None:
            old.end(StreamStop.SUPERSEDED)  # outside the book's lock (lock order)
        return stream

    def release(self, stream: CommandStream) -> None:
        """``stream`` is done: forget it, unless a newer one replaced it already."""
        with self._lock:
            if self._current.get(stream.robot_id) is stream:
                del self._current[stream.robot_id]

    def current(self, robot_id: str) -> CommandStream | None:
        with self._lock:
            return self._current.get(robot_id)

    def stop(self, robot_id: str, request_id: str | None = None) -> CommandStream | None:
        """End the robot's stream with a zero Twist and STOPPED; returns the stream it
        ended. With ``request_id``, only the stream of that request: a stop meant for
        an older stream leaves the newer one driving. With no stream at all, a zero
        Twist all the same."""
        stream = self.current(robot_id)
        if stream is None:
            if request_id is None:
                self._output.zero(robot_id)
            return None
        if request_id is not None and stream.request_id != request_id:
            return None
        return stream if stream.end(StreamStop.STOPPED) else None

    def heartbeat(self, robot_id: str) -> None:
        """On a Zenoh callback thread, hundreds of times a second: one dict read (atomic
        under the GIL, so no lock) and a float store."""
        stream = self._current.get(robot_id)
        if stream is not None:
            stream.heartbeat(time.monotonic())

    def end_all(self, reason: str) -> int:
        with self._lock:
            streams = list(self._current.values())
        return sum(stream.end(reason) for stream in streams)

    def __len__(self) -> int:
        with self._lock:
            return len(self._current)


def _in_pass(entry: tuple[float, int, CommandStream]) -> tuple[int, int]:
    due, _, stream = entry
    return round(due / TICK_S), stream.rank


class Lateness:
    """How late the scheduler fired, in 0.1 ms buckets up to 200 ms (O(1) per firing)."""

    BUCKET_S = 1e-4
    BUCKETS = 2000

    def __init__(self) -> None:
        self.counts = [0] * (self.BUCKETS + 1)  # the last bucket: 200 ms or later
        self.fired = 0

    def add(self, late_s: float) -> None:
        self.counts[min(self.BUCKETS, max(0, int(late_s / self.BUCKET_S)))] += 1
        self.fired += 1

    def quantile_ms(self, q: float) -> float:
        """The upper edge of the bucket holding quantile ``q`` (0 with no firing)."""
        rank, seen = q * self.fired, 0
        for bucket, count in enumerate(self.counts):
            seen += count
            if count and seen >= rank:
                return round((bucket + 1) * self.BUCKET_S * 1000.0, 1)
        return 0.0

    def summary(self) -> dict[str, float]:
        return {
            "fired": self.fired,
            "late_p50_ms": self.quantile_ms(0.5),
            "late_p99_ms": self.quantile_ms(0.99),
            "late_max_ms": self.quantile_ms(1.0),
        }


class CommandScheduler:
    """One thread that fires every streaming :class:`CommandStream` when it is due, all
    the streams due by the time it wakes in one pass; ``lateness`` says how far behind
    each firing was, ``passes`` how many wake-ups it took (both logged at shutdown)."""

    def __init__(self, name: str = "wayplan-cmd-vel") -> None:
        self.name = name
        self._heap: list[tuple[float, int, CommandStream]] = []
        self._order = itertools.count()  # ties in due time: first added, first fired
        self._changed = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._firing = 0  # streams taken off the heap for this pass, not yet fired
        self.passes = 0  # wake-ups that fired something
        self.lateness = Lateness()

    def start(self) -> None:
        self._thread.start()

    def add(self, stream: CommandStream, due: float) -> None:
        with self._changed:
            entry = (due, next(self._order), stream)
            heapq.heappush(self._heap, entry)
            if self._heap[0] is entry:  # the new earliest: re-arm the wait
                self._changed.notify()

    def __len__(self) -> int:
        with self._changed:
            return len(self._heap) + self._firing

    def close(self) -> None:
        with self._changed:
            self._closed = True
            self._changed.notify()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def _run(self) -> None:
        heap, lateness = self._heap, self.lateness
        due_now: list[tuple[float, int, CommandStream]] = []
        while True:
            with self._changed:
                while not self._closed:
                    if heap:
                        wait = heap[0][0] - time.monotonic()
                        if wait <= 0:
                            break
                        self._changed.wait(wait)
                    else:
                        self._changed.wait()
                if self._closed:
                    return
                # Every stream due by now, in one pass: on the tick grid, the streams
                # that share a tick wake the thread once between them.
                now = time.monotonic()
                while heap and heap[0][0] <= now:
                    due_now.append(heapq.heappop(heap))
                # Tick by tick, and within a tick always in the same order, so a stream's
                # place in its pass (and its share of the pass's time) is the same every
                # period: due times that share a tick differ by float rounding only.
                due_now.sort(key=_in_pass)
                self._firing = len(due_now)
                self.passes += 1
            for due, _, stream in due_now:
                self._firing -= 1  # the stream being fired is off the scheduler
                now = time.monotonic()
                lateness.add(now - due)
                try:
                    following = stream.fire(now)
                except Exception:  # a bug: end this stream, keep pacing the others
                    log.exception("command stream for robot %s failed", stream.robot_id)
                    stream.abort()
                    following = None
                if following is not None:
                    self.add(stream, following)
            due_now.clear()
