"""The command-stream state machine and its scheduler, without Zenoh: a recording
output stands for the robot's keys, and ``fire(now)`` is driven with chosen times, so
the schedule is checked exactly rather than against the wall clock."""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
import pytest

from wayplan.transports.zenoh.command_streams import (
    BATCH,
    TICK_S,
    CommandScheduler,
    CommandStream,
    Lateness,
    Phase,
    StreamBook,
)

RATE = 20.0


class Recorder:
    """Every publication, in order: ("status", status, extra), ("path",),
    ("command", seq), ("zero", request_id)."""

    def __init__(self) -> None:
        self.out: list[tuple] = []
        self.finals = threading.Semaphore(0)
        self.channels = 0  # open cmd_vel channels

    def status(self, stream: CommandStream, status: str, message: str, **extra: Any) -> None:
        self.out.append(("status", stream.request_id, status, extra))
        if status != "ACCEPTED":
            self.finals.release()

    def path(self, stream: CommandStream, body: bytes) -> None:
        self.out.append(("path", stream.request_id))

    def open_commands(self, stream: CommandStream) -> str:
        self.channels += 1
        return f"channel of {stream.request_id}"

    def command(self, stream: CommandStream, seq: int, t: float, v: float, w: float) -> None:
        assert stream.channel == f"channel of {stream.request_id}"
        self.out.append(("command", stream.request_id, seq))

    def close_commands(self, stream: CommandStream) -> None:
        self.channels -= 1

    def zero(self, robot_id: str, request_id: str | None = None) -> None:
        self.out.append(("zero", request_id))


def commands(n: int, rate: float = RATE) -> np.ndarray:
    t = np.arange(n) / rate
    return np.column_stack([t, np.full(n, 0.3), np.zeros(n)])


def streaming(
    book: StreamBook,
    robot: str = "r",
    rid: str = "a",
    n: int = 10,
    *,
    realtime: bool = True,
    heartbeat_timeout_s: float | None = None,
) -> tuple[CommandStream, float]:
    stream = book.begin(robot)
    assert stream.open(
        rid, asks_commands=True, realtime=realtime, heartbeat_timeout_s=heartbeat_timeout_s
    )
    assert stream.publish_path(b"{}")
    t0 = stream.start_streaming(commands(n), final_status="SUCCEEDED", final_message="")
    assert t0 is not None
    return stream, t0


def test_the_schedule_is_absolute_a_late_firing_shifts_nothing() -> None:
    out = Recorder()
    stream, t0 = streaming(StreamBook(out), n=6)
    assert stream.fire(t0) == pytest.approx(t0 + 0.05)
    # 120 ms late: commands 1 and 2 were both due; the next stays at t0 + 3/rate.
    assert stream.fire(t0 + 0.12) == pytest.approx(t0 + 0.15)
    assert stream.fire(t0 + 0.149) == pytest.approx(t0 + 0.15)  # early: nothing sent
    assert [o[2] for o in out.out if o[0] == "command"] == [0, 1, 2]
    assert stream.fire(t0 + 1.0) is None  # the rest, then the final status
    assert out.out[-1] == ("status", "a", "SUCCEEDED", {"commands_sent": 6, "duration_s": 1.0})
    assert stream.phase is Phase.DONE


def test_a_stream_sent_as_fast_as_possible_goes_in_batches() -> None:
    out = Recorder()
    stream, t0 = streaming(StreamBook(out), n=BATCH + 10, realtime=False)
    assert stream.fire(t0) == t0  # again at once, after the other streams due by now
    assert len([o for o in out.out if o[0] == "command"]) == BATCH
    assert stream.fire(t0) is None
    assert out.out[-1][2] == "SUCCEEDED" and stream.commands_sent == BATCH + 10


def test_a_lost_heartbeat_ends_the_stream_with_a_zero_twist() -> None:
    out = Recorder()
    stream, t0 = streaming(StreamBook(out), n=100, heartbeat_timeout_s=0.3)
    stream.heartbeat(t0)
    assert stream.fire(t0) == pytest.approx(t0 + 0.05)
    stream.heartbeat(t0 + 0.2)
    # The watchdog wakes the stream when the heartbeat would be overdue.
    assert stream.fire(t0 + 0.45) == pytest.approx(t0 + 0.5 + 1e-4)
    assert stream.fire(t0 + 0.5 + 2e-4) is None
    assert out.out[-2:] == [
        ("zero", "a"),
        ("status", "a", "HEARTBEAT_LOST", {"commands_sent": 10, "duration_s": 0.45}),
    ]


def test_nothing_follows_the_final_status_of_a_superseded_stream() -> None:
    out = Recorder()
    book = StreamBook(out)
    old, t0 = streaming(book, rid="old", n=100)
    old.fire(t0)
    new = book.begin("r")  # a newer request arrives
    assert out.out[-1] == ("status", "old", "SUPERSEDED", {"commands_sent": 1, "duration_s": 0.0})
    assert old.fire(t0 + 1.0) is None  # the scheduler finds it done: no command
    assert old.end("STOPPED") is False
    assert [o for o in out.out if o[0] == "zero"] == []  # the new stream drives next
    assert book.current("r") is new and len(book) == 1


def test_a_stream_ended_while_queued_says_so_once_decoded() -> None:
    out = Recorder()
    book = StreamBook(out)
    queued = book.begin("r")
    book.begin("r")  # supersedes it before a worker read it: no id to report yet
    assert out.out == []
    assert queued.cancel.is_set()
    assert not queued.open("q", asks_commands=False, realtime=False, heartbeat_timeout_s=None)
    assert out.out == [("status", "q", "SUPERSEDED", {})]
    assert not queued.publish_path(b"{}")


def test_stop_ends_only_the_named_request_and_always_zeroes_a_robot_without_one() -> None:
    out = Recorder()
    book = StreamBook(out)
    stream, _ = streaming(book, rid="a")
    assert book.stop("r", "b") is None and stream.phase is Phase.STREAMING
    assert book.stop("r", "a") is stream
    assert out.out[-2:] == [
        ("zero", "a"),
        ("status", "a", "STOPPED", {"commands_sent": 0, "duration_s": 0.0}),
    ]
    assert book.current("r") is None
    book.stop("idle")
    assert out.out[-1] == ("zero", None)


def test_one_scheduler_thread_runs_many_streams_to_their_end() -> None:
    out = Recorder()
    book = StreamBook(out)
    scheduler = CommandScheduler()
    scheduler.start()
    try:
        for i in range(20):
            stream, due = streaming(book, robot=f"r{i}", rid=f"s{i}", n=5 + i)
            scheduler.add(stream, due)
        for _ in range(20):
            assert out.finals.acquire(timeout=10.0)
    finally:
        scheduler.close()
    for i in range(20):
        sent = [o[2] for o in out.out if o[0] == "command" and o[1] == f"s{i}"]
        assert sent == list(range(5 + i))
    assert len(book) == 0 and len(scheduler) == 0 and out.channels == 0


def test_a_stream_starts_on_the_tick_grid_and_every_due_time_stays_on_it() -> None:
    out = Recorder()
    before = time.monotonic()
    stream, t0 = streaming(StreamBook(out), n=20)
    ticks = t0 / TICK_S
    assert ticks == pytest.approx(round(ticks), abs=1e-6)  # on the grid
    # The first tick at or after the start (to the float rounding of the grid).
    assert before - 1e-9 <= t0 < time.monotonic() + TICK_S
    due = t0
    for _ in range(10):
        due = stream.fire(due)
        assert due is not None
        assert (due - t0) / TICK_S == pytest.approx(round((due - t0) / TICK_S), abs=1e-6)


def test_the_streams_due_in_one_tick_are_fired_in_one_pass_in_the_order_they_began() -> None:
    out = Recorder()
    book = StreamBook(out)
    scheduler = CommandScheduler()
    streams = [streaming(book, robot=f"r{i}", rid=f"s{i}", n=1)[0] for i in range(20)]
    tick = round(time.monotonic() / TICK_S) * TICK_S + 0.05
    # Added last first, with due times that differ by float rounding (the later streams
    # the earlier): the pass still fires them in the order they began.
    for i, stream in reversed(list(enumerate(streams))):
        scheduler.add(stream, tick - i * 1e-12)
    assert len(scheduler) == 20
    scheduler.start()  # everything is queued before the thread first looks
    try:
        for _ in range(20):
            assert out.finals.acquire(timeout=10.0)
    finally:
        scheduler.close()
    assert scheduler.passes == 1 and scheduler.lateness.fired == 20
    assert [o[1] for o in out.out if o[0] == "command"] == [f"s{i}" for i in range(20)]
    assert len(book) == 0 and len(scheduler) == 0


def test_a_heartbeat_through_the_book_feeds_only_the_robots_current_stream() -> None:
    book = StreamBook(Recorder())
    old, _ = streaming(book, rid="old", n=100, heartbeat_timeout_s=0.3)
    new, _ = streaming(book, rid="new", n=100, heartbeat_timeout_s=0.3)  # supersedes old
    beat, before = old.last_heartbeat, time.monotonic()
    book.heartbeat("r")
    book.heartbeat("nobody")  # no stream: nothing to feed, no error
    assert new.last_heartbeat >= before and old.last_heartbeat == beat
    assert new.fire(new.last_heartbeat + 0.29) is not None  # within the timeout: driving


def test_lateness_quantiles_come_from_its_buckets() -> None:
    late = Lateness()
    assert late.summary() == {
        "fired": 0,
        "late_p50_ms": 0.0,
        "late_p99_ms": 0.0,
        "late_max_ms": 0.0,
    }
    for ms in [0.05] * 98 + [3.0, 500.0]:
        late.add(ms / 1000.0)
    late.add(-0.001)  # early (a wake-up before its time) counts as on time
    summary = late.summary()
    assert summary["fired"] == 101
    assert summary["late_p50_ms"] == 0.1  # the first bucket's upper edge
    assert summary["late_p99_ms"] == 3.1
    assert summary["late_max_ms"] == 200.1  # the overflow bucket: 200 ms or later
