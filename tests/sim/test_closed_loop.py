"""The closed loop: the simulated robot (ray-cast scans, unicycle), driven by the
``potential_field`` step at dt = 0.1 through a real HTTP server and a real Zenoh
replica (queryable and robot channel) on 127.0.0.1, reaches its goal around a convex
obstacle; so does each Bug avoider (bug1, bug2, tangent_bug) over HTTP and Zenoh, on
scenes the offline Bug planner solves. Every command the service sends is within the
robot's limits, and no pose of the robot collides."""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import zenoh
from transports.zenoh_harness import InProcessReplica, LivelinessWatch, open_peer, replica_settings

from wayplan.engine import Engine
from wayplan.grid import Grid
from wayplan.models import StepRequest
from wayplan.server import BackgroundServer
from wayplan.settings import WayplanSettings
from wayplan_client import HttpClient, ZenohClient
from wayplan_sim import Limits, Robot, Run, UnicycleState, collides, drive

from . import scenes

DT = 0.1
START = UnicycleState(*scenes.START)
GOAL = scenes.GOAL
ROBOT = Robot(0.2, Limits(0.5, 1.5, 1.0, 3.0, min_linear_speed=0.0))
# The straight 8 m at full speed is 160 ticks; going around may cost half as much again.
MAX_TICKS = 400
EPS = 1e-9
SCENES = scenes.SCENES
_room = scenes.room


def _check(run: Run, grid: Grid, max_ticks: int = MAX_TICKS) -> None:
    assert run.status == "GOAL_REACHED", (run.status, len(run.ticks), run.final)
    assert len(run.ticks) <= max_ticks
    assert math.dist((run.final.x, run.final.y), GOAL) <= 0.15
    limits = ROBOT.limits
    for tick in run.ticks:
        v, w = tick.command.linear, tick.command.angular
        assert -EPS <= v <= limits.max_linear_speed + EPS, tick
        assert abs(w) <= limits.max_angular_speed + EPS, tick
        assert abs(v - tick.state.v) <= limits.max_linear_accel * DT + EPS, tick
        assert abs(w - tick.state.omega) <= limits.max_angular_accel * DT + EPS, tick
    hits = [pose for pose in run.poses if collides(grid, pose, radius=ROBOT.radius)]
    assert not hits, f"{len(hits)} poses collide, first {hits[0]}"
    # It went around the obstacle, not through it: it passed beside the obstacle's centre.
    beside = [pose for pose in run.poses if abs(pose[0] - 5.0) < 0.05]
    assert beside and all(abs(pose[1] - 3.0) > 0.8 for pose in beside)


def _drive(
    step_fn, scene: tuple[str, float], avoider: str = "potential_field", max_ticks: int = MAX_TICKS
) -> tuple[Run, Grid]:
    grid = _room(*scene)
    run = drive(step_fn, grid, START, GOAL, ROBOT, dt=DT, max_ticks=max_ticks, avoider=avoider)
    return run, grid


# The Bug avoiders follow the obstacle's boundary (Bug1 all the way round first), at the
# speed boundary following allows: room for a full circuit and the way back.
BUGS = ("bug1", "bug2", "tangent_bug")
BUG_TICKS = 2000


def _offline_succeeds(avoider: str, grid: Grid) -> None:
    """The scene is one the offline planner of the same family solves (tangent_bug has
    none: bug2 stands in)."""
    from wayplan.models import PlanRequest

    planner = "bug1" if avoider == "bug1" else "bug2"
    result = Engine(WayplanSettings(zenoh_enabled=False)).plan(
        PlanRequest.model_validate(
            {
                "map": scenes.costmap_spec(grid),
                "start": {"x": START.x, "y": START.y},
                "goal": {"x": GOAL[0], "y": GOAL[1]},
                "planner": planner,
                "robot": {"radius": ROBOT.radius},
            }
        )
    )
    assert result.status == "SUCCEEDED", (planner, result.message)


@pytest.mark.parametrize("scene", SCENES, ids=[f"{kind}{offset:+}" for kind, offset in SCENES])
def test_in_process_step_reaches_the_goal(engine: Engine, scene) -> None:
    _check(*_drive(lambda request: engine.step(StepRequest.model_validate(request)), scene))


# ------------------------------------------------------------------ HTTP


@pytest.fixture(scope="module")
def http_client() -> Iterator[HttpClient]:
    settings = WayplanSettings(zenoh_enabled=False, workers=1, step_workers=1)
    with BackgroundServer(settings) as server, HttpClient(server.url) as client:
        yield client


@pytest.mark.parametrize("scene", SCENES, ids=[f"{kind}{offset:+}" for kind, offset in SCENES])
def test_http_step_drives_the_robot_to_the_goal(http_client: HttpClient, scene) -> None:
    _check(*_drive(http_client.step, scene))


@pytest.mark.parametrize("avoider", BUGS)
def test_http_bug_steps_drive_the_robot_to_the_goal(http_client: HttpClient, avoider: str) -> None:
    run, grid = _drive(http_client.step, SCENES[0], avoider, BUG_TICKS)
    _offline_succeeds(avoider, grid)
    _check(run, grid, BUG_TICKS)


# ----------------------------------------------------------------- Zenoh


@pytest.fixture(scope="module")
def replica() -> Iterator[InProcessReplica]:
    with InProcessReplica(replica_settings("driver", state_key="closed-loop-key-0123456789")) as r:
        yield r


def test_zenoh_step_query_drives_the_robot_to_the_goal(replica: InProcessReplica) -> None:
    with ZenohClient(replica.endpoint, timeout_s=20.0) as client:
        assert client.wait_for_replicas(1, 10.0)
        _check(*_drive(client.step, SCENES[0]))


@pytest.mark.parametrize("avoider", BUGS)
def test_zenoh_bug_steps_drive_the_robot_to_the_goal(
    replica: InProcessReplica, avoider: str
) -> None:
    with ZenohClient(replica.endpoint, timeout_s=20.0) as client:
        assert client.wait_for_replicas(1, 10.0)
        run, grid = _drive(client.step, SCENES[1], avoider, BUG_TICKS)
    _offline_succeeds(avoider, grid)
    _check(run, grid, BUG_TICKS)


class RobotChannel:
    """A robot on ``wayplan/robot/<id>/``: it puts each request on ``step/request``
    (tagged with a request id) and drives on the Twist that comes on ``cmd_vel``; the
    whole reply comes on ``step/status``. Each answered request brings exactly one of
    each, so the n-th command belongs to the n-th answered request."""

    def __init__(self, session: zenoh.Session, robot_id: str) -> None:
        base = f"wayplan/robot/{robot_id}"
        self.session, self.request_key = session, f"{base}/step/request"
        self._arrived = threading.Condition()
        self._commands: list[dict[str, Any]] = []
        self._statuses: dict[str, dict[str, Any]] = {}
        self._sent = 0
        self._answered = 0
        self._subs = [
            session.declare_subscriber(f"{base}/cmd_vel", self._on_command),
            session.declare_subscriber(f"{base}/step/status", self._on_status),
        ]

    def _on_command(self, sample: zenoh.Sample) -> None:
        with self._arrived:
            self._commands.append(json.loads(sample.payload.to_bytes()))
            self._arrived.notify_all()

    def _on_status(self, sample: zenoh.Sample) -> None:
        status = json.loads(sample.payload.to_bytes())
        with self._arrived:
            self._statuses[status.get("request_id") or ""] = status
            self._arrived.notify_all()

    def exchange(self, request: dict[str, Any], timeout_s: float = 10.0):
        """Put ``request`` and wait for its status and its command; None when they did
        not both come within ``timeout_s``."""
        self._sent += 1
        tag = f"tick-{self._sent}"
        self.session.put(self.request_key, json.dumps({**request, "request_id": tag}))
        with self._arrived:
            if not self._arrived.wait_for(
                lambda: tag in self._statuses and len(self._commands) > self._answered,
                timeout_s,
            ):
                return None
            self._answered += 1
            return self._statuses.pop(tag), self._commands[self._answered - 1]

    def step(self, request: dict[str, Any]) -> dict[str, Any]:
        answered = self.exchange(request)
        assert answered is not None, "no cmd_vel and step/status for a step request"
        status, command = answered
        assert "error" not in status, status
        assert command == status["command"]  # cmd_vel carries the reply's Twist
        return {**status, "command": command}

    def wait_ready(self, request: dict[str, Any]) -> None:
        """Probe until the replica's subscription matches ours: a put before that is
        lost, as Zenoh puts are."""
        for _ in range(50):
            if self.exchange(request, 0.5) is not None:
                return
        raise AssertionError("the replica never answered on the robot channel")

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


def test_robot_channel_drives_the_robot_to_the_goal(replica: InProcessReplica) -> None:
    session = open_peer(connect=[replica.endpoint])
    watch = LivelinessWatch(session)
    channel = RobotChannel(session, "sim1")
    try:
        assert watch.wait(lambda alive: "driver" in alive, 10.0), "replica token never seen"
        grid = _room(*SCENES[1])
        probe = {"pose": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": {"x": 1.0, "y": 0.0}}
        channel.wait_ready({**probe, "scan": _empty_scan(), "robot": ROBOT.message()})
        run = drive(channel.step, grid, START, GOAL, ROBOT, dt=DT, max_ticks=MAX_TICKS)
        _check(run, grid)
    finally:
        channel.close()
        watch.close()
        session.close()


def _empty_scan() -> dict[str, Any]:
    return {
        "angle_min": 0.0,
        "angle_max": 0.0,
        "angle_increment": 0.1,
        "range_min": 0.05,
        "range_max": 8.0,
        "ranges": [None],
    }


def test_tangent_bug_in_free_space_drives_within_five_percent_of_the_distance(
    http_client: HttpClient,
) -> None:
    """No obstacle between start and goal (only the room's walls, out of the way): the
    driven path is at most 5 % longer than the straight start-goal distance D."""
    grid = _room("disc", 10.0)  # the disc is pushed out of the room
    run = drive(
        http_client.step, grid, START, GOAL, ROBOT, dt=DT, max_ticks=MAX_TICKS,
        avoider="tangent_bug",
    )  # fmt: skip
    assert run.status == "GOAL_REACHED", run.status
    xy = np.array([pose[:2] for pose in run.poses])
    driven = float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
    direct = math.dist((START.x, START.y), GOAL)
    assert direct - 0.15 <= driven <= 1.05 * direct, (driven, direct)
