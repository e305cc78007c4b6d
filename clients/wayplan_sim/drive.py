"""The closed control loop of a simulated robot: scan, step request, command, move.

Each tick ray-casts the robot's scan on the map, asks an online avoider for a command
through ``step_fn`` (one ``StepRequest`` as a JSON-ready dict in, the ``StepResult``
out, as a dict or a model), and holds the command for ``dt`` on the unicycle. The
step function decides the transport: an HTTP or Zenoh client, a robot channel, or the
engine in-process; the loop is the same for all of them. The avoider's ``state``
token goes back with the next request unchanged, as the step API asks.

The scan comes from the grid by default; ``scanner`` replaces it (an exact scan of a
scene of discs and walls, in the tests). A ``collides`` check ends the run at the
first pose that hits something, as a real robot's bumper would.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wayplan.grid import Grid
from wayplan.kinematics import Limits, Twist
from wayplan_sim.laser import ScanGeometry, blocking_cells, simulate_scan
from wayplan_sim.unicycle import UnicycleState, step

StepFn = Callable[[dict[str, Any]], Any]
Pose = tuple[float, float, float]
Scanner = Callable[[Pose], dict[str, Any]]

RUNNING = "RUNNING"
COLLIDED = "COLLIDED"  # not a step status: the simulated robot hit something


@dataclass(frozen=True, slots=True)
class Robot:
    """The simulated robot: a disc of ``radius`` (m) with its velocity limits."""

    radius: float
    limits: Limits

    def message(self) -> dict[str, float]:
        """The ``robot`` field of a StepRequest."""
        limits = self.limits
        return {
            "radius": self.radius,
            "max_linear_speed": limits.max_linear_speed,
            "max_angular_speed": limits.max_angular_speed,
            "max_linear_accel": limits.max_linear_accel,
            "max_angular_accel": limits.max_angular_accel,
        }


@dataclass(frozen=True, slots=True)
class Tick:
    """One control period: the robot before it, and the avoider's reply."""

    state: UnicycleState  # pose and velocity when the scan was taken
    command: Twist  # as the avoider sent it, before the robot applies its limits
    status: str
    mode: str
    events: tuple[str, ...]
    reply: Mapping[str, Any] = field(default_factory=dict, compare=False)  # the whole reply


@dataclass(slots=True)
class Run:
    """A whole drive: every tick, the last robot state and how it ended."""

    final: UnicycleState
    ticks: list[Tick] = field(default_factory=list)
    status: str = RUNNING  # the last reply's status; RUNNING when out of ticks; COLLIDED

    @property
    def states(self) -> list[UnicycleState]:
        """Every state the robot was in, from the start to ``final``."""
        states = [tick.state for tick in self.ticks]
        if not states or states[-1] is not self.final:  # it moved after the last reply
            states.append(self.final)
        return states

    @property
    def poses(self) -> list[tuple[float, float, float]]:
        """Every pose the robot took, from the start to ``final``."""
        return [(s.x, s.y, s.yaw) for s in self.states]

    @property
    def length(self) -> float:
        """Metres driven (the chords between the poses)."""
        xy = np.asarray(self.poses)[:, :2]
        return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def step_request(
    robot: Robot,
    state: UnicycleState,
    goal: tuple[float, ...],
    scan: dict[str, Any],
    *,
    dt: float,
    avoider: str = "potential_field",
    options: Mapping[str, Any] | None = None,
    token: str | None = None,
    path: Any = None,
) -> dict[str, Any]:
    """The StepRequest of one tick, JSON-ready. ``goal`` is ``(x, y)`` or ``(x, y,
    yaw)``; ``path`` (the ``follow`` avoider's) is sent as given."""
    request = {
        "avoider": avoider,
        "pose": {"x": state.x, "y": state.y, "yaw": state.yaw},
        "goal": dict(zip(("x", "y", "yaw"), goal, strict=False)),
        "scan": scan,
        "robot": robot.message(),
        "velocity": {"linear": state.v, "angular": state.omega},
        "dt": dt,
        "options": dict(options or {}),
        "state": token,
    }
    if path is not None:
        request["path"] = path
    return request


def reply_fields(result: Any) -> dict[str, Any]:
    """A StepResult as a plain dict, whether it came as JSON or as a model."""
    if isinstance(result, Mapping):
        return dict(result)
    return result.model_dump(mode="json")


def grid_scanner(grid: Grid, geometry: ScanGeometry = ScanGeometry()) -> Scanner:
    """Ray-cast scans of ``grid`` from the robot's centre (one buffer, reused)."""
    blocked = blocking_cells(grid)
    ranges = np.empty(geometry.beams)

    def scan(pose: Pose) -> dict[str, Any]:
        return simulate_scan(grid, pose, geometry, blocked=blocked, out=ranges).to_message()

    return scan


def drive(
    step_fn: StepFn,
    grid: Grid | None,
    start: UnicycleState,
    goal: tuple[float, ...],
    robot: Robot,
    *,
    dt: float = 0.1,
    max_ticks: int = 1000,
    avoider: str = "potential_field",
    options: Mapping[str, Any] | None = None,
    geometry: ScanGeometry = ScanGeometry(),
    on_tick: Callable[[Tick], None] | None = None,
    path: Any = None,
    scanner: Scanner | None = None,
    collides: Callable[[Pose], bool] | None = None,
) -> Run:
    """Drive from ``start`` toward ``goal`` until the avoider's status is no longer
    RUNNING (GOAL_REACHED, LOCAL_MINIMUM, UNREACHABLE), ``max_ticks`` have passed, or
    a pose ``collides`` (status COLLIDED, ``final`` the first colliding pose).

    The scanner sits at the robot's centre; the map is static. ``on_tick`` sees each
    tick as it happens (a viewer, a log, a pacer). After a final reply the robot does
    not move: ``final`` is where the avoider said its last word."""
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number, got {dt}")
    if scanner is None:
        if grid is None:
            raise ValueError("give a grid to scan, or a scanner")
        scanner = grid_scanner(grid, geometry)
    run = Run(final=start)
    state, token = start, None
    for _ in range(max_ticks):
        request = step_request(
            robot,
            state,
            goal,
            scanner((state.x, state.y, state.yaw)),
            dt=dt,
            avoider=avoider,
            options=options,
            token=token,
            path=path,
        )
        reply = reply_fields(step_fn(request))
        command = Twist(
            float(reply["command"]["linear"]["x"]), float(reply["command"]["angular"]["z"])
        )
        tick = Tick(state, command, reply["status"], reply["mode"], tuple(reply["events"]), reply)
        run.ticks.append(tick)
        run.status = reply["status"]
        if on_tick is not None:
            on_tick(tick)
        if reply["status"] != RUNNING:
            break
        state, token = step(state, command, dt, robot.limits), reply["state"]
        run.final = state
        if collides is not None and collides((state.x, state.y, state.yaw)):
            run.status = COLLIDED
            break
    return run


__all__ = [
    "COLLIDED",
    "Robot",
    "Run",
    "Scanner",
    "StepFn",
    "Tick",
    "drive",
    "grid_scanner",
    "reply_fields",
    "step_request",
]
