"""Robot command streams over Zenoh, end to end: the service in its own process
(``wayplan serve --no-http``), the robot in this one, real sessions on 127.0.0.1.

What a robot sees on ``wayplan/robot/<id>/*`` is recorded by one subscriber
(:class:`RobotTape`), so "in order" and "nothing after" are checked on the order the
messages arrived in. Supersede while planning and shutdown use an in-process replica
whose engine holds plans at a gate, to control when planning ends.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import statistics
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

from wayplan.engine import Engine
from wayplan.models import PlanRequest
from wayplan.transports.zenoh.protocol import owner
from wayplan_client import PlanResult, RobotStatus, StreamCommand, WayplanError, ZenohClient

from .polling import wait_for
from .zenoh_harness import (
    GatedEngine,
    InProcessReplica,
    LivelinessWatch,
    ReplicaProcess,
    RobotTape,
    endpoint,
    open_peer,
    replica_settings,
    session_seeing,
)

START_TIMEOUT_S = 60.0
RATE_HZ = 20.0
LIMITS = {
    "max_linear_speed": 0.5,
    "max_angular_speed": 1.0,
    "max_linear_accel": 0.8,
    "max_angular_accel": 2.0,
}
EPS = 1e-9


def corridor(width: int, height: int = 20) -> dict[str, Any]:
    """An empty occupancy grid at 0.05 m a cell."""
    return {
        "kind": "occupancy_grid",
        "width": width,
        "height": height,
        "resolution": 0.05,
        "encoding": "base64",
        "data": base64.b64encode(bytes(width * height)).decode(),
    }


def stream_request(
    request_id: str, length_cells: int = 20, *, realtime: bool = True, **commands: Any
) -> dict[str, Any]:
    """Straight along a corridor, ``length_cells`` x 5 cm, with commands at 20 Hz; no
    heartbeat watchdog unless ``heartbeat_timeout_s`` is given."""
    commands = {"heartbeat_timeout_s": None, **commands}
    return {
        "map": corridor(length_cells + 10),
        "start": {"cell": [5, 10]},
        "goal": {"cell": [5 + length_cells, 10]},
        "request_id": request_id,
        "commands": {"rate_hz": RATE_HZ, "realtime": realtime, **LIMITS, **commands},
    }


SHORT = 20  # 1 m: about 2.5 s of commands
LONG = 190  # 9.5 m: about 20 s, always cancelled long before its end


class Service:
    def __init__(self, log_dir: Path) -> None:
        self.process = ReplicaProcess("streams", [], log_dir)
        self.session = open_peer(connect=[self.process.endpoint])
        watch = LivelinessWatch(self.session)
        try:
            if not watch.wait(lambda alive: "streams" in alive, START_TIMEOUT_S):
                raise AssertionError(f"no token:\n{self.process.log_text()[-3000:]}")
        finally:
            watch.close()

    def client(self, **options: Any) -> ZenohClient:
        return ZenohClient(session=self.session, **options)

    def put(self, key: str, body: Any = b"") -> None:
        payload = body if isinstance(body, bytes) else json.dumps(body)
        self.session.put(key, payload, encoding=zenoh.Encoding.APPLICATION_JSON)

    def close(self) -> None:
        self.session.close()
        self.process.stop()


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    running = Service(tmp_path_factory.mktemp("streams"))
    try:
        yield running
    finally:
        running.close()


@pytest.fixture
def tape(service: Service, request: pytest.FixtureRequest) -> Iterator[RobotTape]:
    recording = RobotTape(service.session, request.node.name.split("[")[0][-40:])
    try:
        yield recording
    finally:
        recording.close()


def twist_of(item: dict[str, Any]) -> tuple[float, float]:
    body = item["body"]
    return body["linear"]["x"], body["angular"]["z"]


def assert_within_limits(commands: np.ndarray, limits: dict[str, float], rate_hz: float) -> None:
    """|v| and |w| within their maxima, and each change (from standing still) within
    accel x dt."""
    dt = 1.0 / rate_hz
    v, w = commands[:, 0], commands[:, 1]
    assert np.all(np.abs(v) <= limits["max_linear_speed"] + EPS), v.max()
    assert np.all(np.abs(w) <= limits["max_angular_speed"] + EPS), np.abs(w).max()
    dv = np.abs(np.diff(np.concatenate([[0.0], v])))
    dw = np.abs(np.diff(np.concatenate([[0.0], w])))
    assert np.all(dv <= limits["max_linear_accel"] * dt + EPS), dv.max()
    assert np.all(dw <= limits["max_angular_accel"] * dt + EPS), dw.max()


# ---------------------------------------------------------------- streams


def test_a_stream_is_path_then_commands_then_status_within_the_limits(
    service: Service, tape: RobotTape
) -> None:
    """As fast as possible, on a path with turns: every command of the plan, in order."""
    request = {
        "map": {"kind": "builtin", "name": "demo"},
        "start": {"cell": [5, 5]},
        "goal": {"cell": [130, 60]},
        "request_id": "order-1",
        "commands": {"rate_hz": RATE_HZ, "heartbeat_timeout_s": None, **LIMITS},
    }
    service.put(f"wayplan/robot/{tape.robot}/plan/request", request)
    final = tape.wait_final("order-1")
    items = tape.of("order-1")
    keys = [item["key"] for item in items]
    assert keys[:2] == ["status", "path"] and keys[-1] == "status", keys[:3]
    assert set(keys[2:-1]) == {"cmd_vel"}
    assert items[0]["body"]["status"] == "ACCEPTED"
    assert final["status"] == "SUCCEEDED" and final["replica"] == "streams"

    path = PlanResult.model_validate(items[1]["body"])
    planned = path.commands.commands_array
    commands = items[2:-1]
    assert final["commands_sent"] == len(commands) == len(planned) > 100
    assert [c["fields"]["seq"] for c in commands] == [str(k) for k in range(len(planned))]
    sent = np.array([twist_of(c) for c in commands])
    # The plan's commands (the result's JSON rounds them to 1e-6; cmd_vel does not).
    np.testing.assert_allclose(sent, planned[:, 1:], rtol=0, atol=1e-6)
    np.testing.assert_allclose([float(c["fields"]["t"]) for c in commands], planned[:, 0])
    assert np.abs(sent[:, 1]).max() > 0.1  # it turns: the angular limits are exercised
    assert_within_limits(sent, LIMITS, RATE_HZ)
    assert sent[-1].tolist() == [0.0, 0.0]  # it ends standing still
    for c in commands:  # each one a whole geometry_msgs/Twist, as on the step channel
        assert c["body"]["linear"].keys() == {"x", "y", "z"} == c["body"]["angular"].keys()


def test_realtime_commands_are_paced_at_the_control_rate(service: Service, tape: RobotTape) -> None:
    service.put(f"wayplan/robot/{tape.robot}/plan/request", stream_request("paced-1", SHORT))
    final = tape.wait_final("paced-1")
    assert final["status"] == "SUCCEEDED", final
    arrivals = [c["at"] for c in tape.commands("paced-1")]
    assert len(arrivals) == final["commands_sent"] > 40
    period = statistics.median(np.diff(arrivals))
    assert abs(period - 1.0 / RATE_HZ) <= 0.1 / RATE_HZ, period
    # The stream took its commands' own time, not less (not sent as fast as possible).
    span = arrivals[-1] - arrivals[0]
    assert span >= 0.9 * (len(arrivals) - 1) / RATE_HZ, span
    assert final["duration_s"] == pytest.approx(span, abs=0.1)


def test_a_newer_request_supersedes_the_running_stream(service: Service, tape: RobotTape) -> None:
    key = f"wayplan/robot/{tape.robot}/plan/request"
    service.put(key, stream_request("old-1", LONG))
    assert tape.wait(lambda items: len(tape.commands("old-1")) >= 5, 20.0), tape.summary()
    service.put(key, stream_request("new-1", SHORT))
    old = tape.wait_final("old-1")
    assert old["status"] == "SUPERSEDED", old
    new = tape.wait_final("new-1")
    assert new["status"] == "SUCCEEDED", new

    items = tape.snapshot()
    acknowledged = next(i for i, item in enumerate(items) if item["body"] is old)
    after = [
        item for item in items[acknowledged + 1 :] if item["fields"].get("request_id") == "old-1"
    ]
    assert after == []  # nothing of the old stream once SUPERSEDED arrived
    sent = tape.commands("old-1")
    assert old["commands_sent"] == len(sent) >= 5
    assert all(c["fields"]["seq"] is not None for c in sent)  # no zero Twist: the new one drives
    assert len(tape.commands("new-1")) == new["commands_sent"] > 40


def test_stop_publishes_a_zero_twist_and_ends_the_stream(service: Service, tape: RobotTape) -> None:
    with service.client() as client:
        service.put(f"wayplan/robot/{tape.robot}/plan/request", stream_request("stop-1", LONG))
        assert tape.wait(lambda items: len(tape.commands("stop-1")) >= 5, 20.0), tape.summary()
        client.stop(tape.robot, "someone-else")  # a stop for another request changes nothing
        client.stop(tape.robot)
    final = tape.wait_final("stop-1")
    assert final["status"] == "STOPPED", final
    time.sleep(3.0 / RATE_HZ)  # a command the service still sent would arrive by now

    items = tape.of("stop-1")
    assert items[-1]["body"] is final
    zero = items[-2]
    assert zero["key"] == "cmd_vel" and "seq" not in zero["fields"]
    assert twist_of(zero) == (0.0, 0.0)
    assert final["commands_sent"] == len(tape.commands("stop-1")) - 1  # all but the zero


def test_a_silent_robot_gets_a_zero_twist_within_the_heartbeat_timeout(
    service: Service, tape: RobotTape
) -> None:
    timeout_s, margin_s = 0.4, 0.35  # the margin: delivery and a loaded machine
    robot = tape.robot
    service.put(
        f"wayplan/robot/{robot}/plan/request",
        stream_request("silent-1", LONG, heartbeat_timeout_s=timeout_s),
    )
    began = last_beat = time.monotonic()
    while last_beat - began < 1.0 or len(tape.commands("silent-1")) < 5:
        service.put(f"wayplan/robot/{robot}/heartbeat")  # alive for a while
        last_beat = time.monotonic()
        time.sleep(0.1)
        assert last_beat - began < 20.0, tape.summary()
    final = tape.wait_final("silent-1", timeout_s + 5.0)
    assert final["status"] == "HEARTBEAT_LOST", final
    zero = tape.commands("silent-1")[-1]
    assert "seq" not in zero["fields"] and twist_of(zero) == (0.0, 0.0)
    silence = zero["at"] - last_beat
    assert timeout_s - 0.05 <= silence <= timeout_s + margin_s, silence
    assert final["commands_sent"] > 20  # it streamed while the robot was heard


# ---------------------------------------------------------------- client


def test_drive_yields_the_stream_and_heartbeats_while_iterated(service: Service) -> None:
    request = stream_request("drive-1", SHORT, heartbeat_timeout_s=0.3)
    with service.client() as client:
        items = list(client.drive("drive-sync", request))
    status, path, *commands, final = items
    assert isinstance(status, RobotStatus) and status.status == "ACCEPTED"
    assert isinstance(path, PlanResult) and path.request_id == "drive-1"
    assert all(isinstance(c, StreamCommand) for c in commands)
    assert isinstance(final, RobotStatus) and final.status == "SUCCEEDED"  # heartbeats held
    assert [c.seq for c in commands] == list(range(final.commands_sent))
    np.testing.assert_allclose(
        [(c.t, c.linear, c.angular) for c in commands],
        path.commands.commands_array,
        rtol=0,
        atol=1e-6,
    )
    assert final.duration_s > 2.0  # 0.3 s of silence would have ended it


def test_closing_the_iterator_stops_the_stream(service: Service, tape: RobotTape) -> None:
    with service.client() as client:
        drive = client.drive(tape.robot, stream_request("close-1", LONG))
        for item in drive:
            if isinstance(item, StreamCommand) and item.seq == 5:
                break
        drive.close()
    final = tape.wait_final("close-1", 5.0)
    assert final["status"] == "STOPPED", final
    count = len(tape.commands("close-1"))
    time.sleep(3.0 / RATE_HZ)
    assert len(tape.commands("close-1")) == count


def test_drive_async_yields_what_drive_yields(service: Service) -> None:
    client = service.client()

    async def run() -> list[Any]:
        request = stream_request("async-1", SHORT, realtime=False)
        async with client.drive_async("drive-async", request) as drive:
            return [item async for item in drive]

    with client:
        items = asyncio.run(run())
        again = list(client.drive("drive-async", stream_request("async-2", SHORT, realtime=False)))
    assert [type(i) for i in items[:2]] == [RobotStatus, PlanResult]
    assert items[-1].status == "SUCCEEDED" and items[-1].commands_sent == len(items) - 3
    assert [(c.linear, c.angular) for c in items[2:-1]] == [
        (c.linear, c.angular) for c in again[2:-1]
    ]


# ----------------------------------------------------- planning, shutdown


@pytest.fixture
def gated() -> Iterator[tuple[InProcessReplica, zenoh.Session]]:
    settings = replica_settings("gated", workers=1, queue_length=4)
    engine = GatedEngine(settings)
    with InProcessReplica(settings, engine=engine) as replica:
        Engine.plan(engine, PlanRequest.model_validate(stream_request("warm", SHORT)))  # compile
        engine.started.clear()
        with session_seeing(replica) as session:
            yield replica, session
        engine.gate.set()


def test_a_newer_request_supersedes_one_planning_or_queued(gated) -> None:
    replica, session = gated
    engine = replica.engine
    tape = RobotTape(session, "r-gated")
    key = "wayplan/robot/r-gated/plan/request"
    try:
        session.put(key, json.dumps(stream_request("planning-1", SHORT)))
        assert engine.started.wait(10.0)  # on the one worker, held at the gate
        session.put(key, json.dumps(stream_request("queued-1", SHORT)))
        first = tape.wait_final("planning-1", 5.0)  # superseded at once, still planning
        assert first["status"] == "SUPERSEDED" and first["commands_sent"] == 0
        session.put(key, json.dumps(stream_request("last-1", SHORT, realtime=False)))
        # Open the gate only once the replica has taken last-1 (it supersedes queued-1
        # before it is admitted): else the freed worker may start queued-1 first.
        assert wait_for(lambda: replica.pool.in_flight == 3, 10.0) is not None
        engine.gate.set()
        assert tape.wait_final("queued-1")["status"] == "SUPERSEDED"
        assert tape.wait_final("last-1")["status"] == "SUCCEEDED"
        assert [i["key"] for i in tape.of("planning-1")] == ["status", "status"]  # no path
        assert [i["body"]["status"] for i in tape.of("queued-1")] == ["SUPERSEDED"]
        assert [i["key"] for i in tape.of("last-1")][:2] == ["status", "path"]
    finally:
        tape.close()


def test_shutdown_ends_a_stream_with_a_zero_twist_and_canceled() -> None:
    with (
        InProcessReplica(replica_settings("closing")) as replica,
        session_seeing(replica) as session,
    ):
        tape = RobotTape(session, "r-closing")
        session.put(
            "wayplan/robot/r-closing/plan/request", json.dumps(stream_request("bye-1", LONG))
        )
        assert tape.wait(lambda items: len(tape.commands("bye-1")) >= 3, 20.0), tape.summary()
        replica.transport.close(grace_s=1.0)
        final = tape.wait_final("bye-1", 5.0)
        assert final["status"] == "CANCELED"
        assert twist_of(tape.of("bye-1")[-2]) == (0.0, 0.0)
        tape.close()


# ------------------------------------------------------------ replica loss


def test_the_stream_dies_with_its_replica_and_the_client_re_requests(tmp_path: Path) -> None:
    hub_at = endpoint()
    hub = open_peer(listen=[hub_at])
    watch = LivelinessWatch(hub)
    replicas = {rid: ReplicaProcess(rid, [hub_at], tmp_path) for rid in ("lose-a", "lose-b")}
    stack = contextlib.ExitStack()
    try:
        assert watch.wait(lambda alive: set(replicas) <= alive, START_TIMEOUT_S)
        robot = next(f"bot{i}" for i in range(100) if owner(f"bot{i}", replicas) == "lose-a")
        client = stack.enter_context(ZenohClient(session=hub))
        lost: list[tuple[str, dict]] = []

        def rerequest(request: dict) -> dict:
            lost.append((request["request_id"], request))
            return {**request, "commands": {**request["commands"], "realtime": False}}

        items = []
        with client.drive(robot, stream_request("lose-1", LONG), rerequest=rerequest) as drive:
            for item in drive:
                items.append(item)
                if isinstance(item, StreamCommand) and item.seq == 5:
                    replicas["lose-a"].kill()
        statuses = [i for i in items if isinstance(i, RobotStatus)]
        assert [(s.status, s.replica) for s in statuses] == [
            ("ACCEPTED", "lose-a"),
            ("ACCEPTED", "lose-b"),
            ("SUCCEEDED", "lose-b"),
        ]
        assert [rid for rid, _ in lost] == ["lose-1"] and drive.attempts == 2
        assert statuses[1].request_id == drive.request_id != "lose-1"
        again = [i for i in items if isinstance(i, StreamCommand) and i.replica == "lose-b"]
        assert len(again) == statuses[-1].commands_sent and again[0].seq == 0

        # Without rerequest, the loss is an error.
        with pytest.raises(WayplanError) as failure:
            for item in client.drive("bot-b", stream_request("lose-2", LONG)):
                if isinstance(item, StreamCommand) and item.seq == 3:
                    replicas["lose-b"].kill()
        assert failure.value.code == "UNAVAILABLE" and "lose-b" in failure.value.message
    finally:
        stack.close()
        for replica in replicas.values():
            replica.stop()
        watch.close()
        hub.close()
