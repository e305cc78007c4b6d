"""One drive of the simulated robot through the service, in one of its modes.

* closed loop (``potential_field``, ``bug1``, ``bug2``, ``tangent_bug``): every control
  period the robot ray-casts its scan and asks the avoider for a command (``drive``);
* ``follow``: one plan without commands, then the ``follow`` avoider stepped along the
  returned path, which travels (base64) in every step request;
* ``stream``: one plan that asks for ``commands``; the robot drives on the Twists of a
  :data:`~wayplan_sim.stream.CommandStream`, holding each for one control period.

The robot is a unicycle with limits (``wayplan_sim.unicycle``) on the map's grid; any
pose that touches an obstacle ends the drive. No printing here: ``watch`` sees each
tick, and the :class:`Outcome` says how it went.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from wayplan.grid import Grid
from wayplan.kinematics import Twist
from wayplan_sim.collision import collides, obstacle_cells
from wayplan_sim.drive import COLLIDED, Robot, Tick, drive
from wayplan_sim.stream import Command, CommandStream, Ended, Pacer, Planned
from wayplan_sim.unicycle import UnicycleState, step

CLOSED_LOOP = ("potential_field", "bug1", "bug2", "tangent_bug")
MODES = ("follow", "stream", *CLOSED_LOOP)
GOAL_REACHED = "GOAL_REACHED"


@dataclass(frozen=True, slots=True)
class Mission:
    """What to drive, where, and how. ``map_spec`` is the JSON-ready wire map the
    service plans on; ``grid`` the same map decoded, which the robot scans and hits."""

    grid: Grid
    map_spec: Mapping[str, Any]
    start: tuple[float, float, float]
    goal: tuple[float, ...]  # (x, y) or (x, y, yaw)
    mode: str
    robot: Robot
    rate_hz: float = 10.0
    max_time_s: float = 120.0
    speedup: float = 1.0  # 0: as fast as the service answers
    planner: str = "astar"
    plan_radius: float | None = None  # the planner's inflation; default: radius + one cell
    goal_tolerance: float = 0.1

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def max_ticks(self) -> int:
        return max(1, math.ceil(self.max_time_s * self.rate_hz))

    def plan_request(self, *, commands: bool) -> dict[str, Any]:
        """The PlanRequest of the ``follow`` and ``stream`` modes, JSON-ready."""
        # One cell more than the body: the path's cell centres then keep the disc off
        # the squares of the lethal cells, which the robot checks exactly.
        radius = (
            self.robot.radius + self.grid.resolution
            if self.plan_radius is None
            else self.plan_radius
        )
        request: dict[str, Any] = {
            "map": dict(self.map_spec),
            "start": dict(zip(("x", "y", "yaw"), self.start, strict=True)),
            "goal": dict(zip(("x", "y", "yaw"), self.goal, strict=False)),
            "planner": self.planner,
            "robot": {"radius": radius},
            "path_encoding": "base64",
        }
        if commands:
            limits = {k: v for k, v in self.robot.message().items() if k != "radius"}
            request["commands"] = {
                **limits,
                "rate_hz": self.rate_hz,
                "max_duration_s": self.max_time_s,
                "follower": {"xy_goal_tolerance": self.goal_tolerance},
            }
        return request

    def avoider_options(self) -> dict[str, Any]:
        key = "xy_goal_tolerance" if self.mode == "follow" else "goal_tolerance"
        return {key: self.goal_tolerance}


@dataclass(slots=True)
class Progress:
    """What the robot knows after a tick: for a progress line."""

    t: float
    pose: tuple[float, float, float]
    speed: float
    distance_left: float
    mode: str


@dataclass(slots=True)
class Outcome:
    reached: bool
    reason: str  # why it ended, for a reader
    sim_time_s: float
    wall_time_s: float
    poses: list[tuple[float, float, float]]
    commands: list[tuple[float, float, float]]  # [t, v, w] as the service sent them
    planned: np.ndarray | None = None  # (n, 3) the planned path's poses, when there was one
    status: str = ""  # the last word: a step or plan status, COLLIDED, OUT_OF_TIME

    @property
    def distance_m(self) -> float:
        xy = np.asarray(self.poses, dtype=np.float64).reshape(-1, 3)[:, :2]
        return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0

    def record(self) -> dict[str, Any]:
        """JSON-ready: the outcome with every pose and command."""
        return {
            "reached": self.reached,
            "status": self.status,
            "reason": self.reason,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "distance_m": self.distance_m,
            "poses": [list(p) for p in self.poses],
            "commands": [list(c) for c in self.commands],
            "planned": None if self.planned is None else self.planned.tolist(),
        }


Watch = Callable[[Progress], None]


class StartCollides(ValueError):
    """The start pose already touches an obstacle (or is off the map)."""


def run_mission(
    mission: Mission,
    *,
    step: Callable[[dict[str, Any]], Any],
    plan: Callable[[dict[str, Any]], Any],
    stream: CommandStream,
    watch: Watch | None = None,
) -> Outcome:
    """Drive ``mission`` with the service's ``step`` and ``plan`` (a client's methods)
    and, in ``stream`` mode, ``stream``."""
    blocked = obstacle_cells(mission.grid)

    def hits(pose: tuple[float, float, float]) -> bool:
        return collides(mission.grid, pose, radius=mission.robot.radius, blocked=blocked)

    if hits(mission.start):
        raise StartCollides(
            f"the start ({mission.start[0]:g}, {mission.start[1]:g}) with radius "
            f"{mission.robot.radius:g} m touches an obstacle or leaves the map"
        )
    started = time.monotonic()
    if mission.mode == "stream":
        outcome = _stream(mission, stream, hits, watch)
    else:
        outcome = _closed_loop(mission, step, plan, hits, watch)
    outcome.wall_time_s = time.monotonic() - started
    return outcome


def _distance_left(mission: Mission, pose: tuple[float, ...]) -> float:
    return math.dist(pose[:2], mission.goal[:2])


def _closed_loop(
    mission: Mission,
    step_fn: Callable[[dict[str, Any]], Any],
    plan: Callable[[dict[str, Any]], Any],
    hits: Callable[[tuple[float, float, float]], bool],
    watch: Watch | None,
) -> Outcome:
    planned, path, avoider = None, None, mission.mode
    if mission.mode == "follow":
        result = plan(mission.plan_request(commands=False))
        if str(_value(result.status)) != "SUCCEEDED":
            return _no_plan(mission, result)
        planned = result.path.poses_array
        path = result.path.model_dump(mode="json")
    pacer = Pacer(mission.speedup)
    commands: list[tuple[float, float, float]] = []

    def on_tick(tick: Tick) -> None:
        t = len(commands) * mission.dt
        commands.append((t, tick.command.linear, tick.command.angular))
        pose = (tick.state.x, tick.state.y, tick.state.yaw)
        if watch is not None:
            watch(Progress(t, pose, tick.state.v, _distance_left(mission, pose), tick.mode))
        pacer.wait(t + mission.dt)  # the command is held for one period

    run = drive(
        step_fn,
        mission.grid,
        UnicycleState(*mission.start),
        mission.goal,
        mission.robot,
        dt=mission.dt,
        max_ticks=mission.max_ticks,
        avoider=avoider,
        options=mission.avoider_options(),
        on_tick=on_tick,
        path=path,
        collides=hits,
    )
    final = run.final
    reached = run.status == GOAL_REACHED
    if reached:
        left = _distance_left(mission, (final.x, final.y))
        reason = f"the avoider reports GOAL_REACHED, {left:.3f} m from the goal"
    elif run.status == COLLIDED:
        reason = f"collided at ({final.x:.2f}, {final.y:.2f})"
    elif run.status == "RUNNING":
        reason = f"out of time: not at the goal after {mission.max_time_s:g} s"
    else:
        message = run.ticks[-1].reply.get("message", "") if run.ticks else ""
        reason = f"the avoider reports {run.status}" + (f": {message}" if message else "")
    status = "OUT_OF_TIME" if run.status == "RUNNING" else run.status
    return Outcome(
        reached, reason, len(run.ticks) * mission.dt, 0.0, run.poses, commands, planned, status
    )


def _stream(
    mission: Mission,
    stream: CommandStream,
    hits: Callable[[tuple[float, float, float]], bool],
    watch: Watch | None,
) -> Outcome:
    state = UnicycleState(*mission.start)
    poses = [mission.start]
    commands: list[tuple[float, float, float]] = []
    planned, ended, collided = None, None, False
    mode = "STREAM"
    for item in stream(mission.plan_request(commands=True)):
        if isinstance(item, Planned):
            if item.result.path is not None and len(item.result.path.poses):
                planned = item.result.path.poses_array
            mode = "FOLLOWING"
            continue
        if isinstance(item, Ended):
            ended = item
            break
        assert isinstance(item, Command)
        commands.append((item.t, item.twist.linear, item.twist.angular))
        state = step(
            state, Twist(item.twist.linear, item.twist.angular), mission.dt, mission.robot.limits
        )
        pose = (state.x, state.y, state.yaw)
        poses.append(pose)
        if watch is not None:
            watch(Progress(item.t + mission.dt, pose, state.v, _distance_left(mission, pose), mode))
        if hits(pose):
            collided = True
            break
    left = _distance_left(mission, poses[-1])
    sim_time = len(commands) * mission.dt
    if collided:
        final = poses[-1]
        return Outcome(
            False, f"collided at ({final[0]:.2f}, {final[1]:.2f})", sim_time, 0.0, poses,
            commands, planned, COLLIDED,
        )  # fmt: skip
    if ended is None:
        return Outcome(
            False, "the command stream ended without a final status", sim_time, 0.0, poses,
            commands, planned, "STREAM_LOST",
        )  # fmt: skip
    reached = ended.status == "REACHED" and left <= mission.goal_tolerance + 1e-6
    if reached:
        reason = f"the stream ended REACHED, {left:.3f} m from the goal"
    elif ended.status == "REACHED":
        reason = f"the stream ended REACHED but the robot is {left:.3f} m from the goal"
    else:
        reason = f"the stream ended {ended.status}" + (
            f": {ended.message}" if ended.message else ""
        )
    return Outcome(reached, reason, sim_time, 0.0, poses, commands, planned, ended.status)


def _value(status: Any) -> Any:
    return getattr(status, "value", status)


def _no_plan(mission: Mission, result: Any) -> Outcome:
    status = str(_value(result.status))
    reason = f"the plan failed: {status}" + (f": {result.message}" if result.message else "")
    return Outcome(False, reason, 0.0, 0.0, [mission.start], [], None, status)


__all__ = [
    "CLOSED_LOOP",
    "MODES",
    "Mission",
    "Outcome",
    "Progress",
    "StartCollides",
    "run_mission",
]
