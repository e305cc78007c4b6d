"""Closed-loop runs of an avoider on exact scans of a ``Scene``: ``wayplan_sim.drive``
(the simulated robot's loop: an exact unicycle, the avoider's state carried, a final
status ends it) with each scan cast on the scene's discs and walls instead of a grid.

The avoider is reached through a ``Stepper``, a function from a StepRequest body to a
StepResult body (both JSON-shaped dicts), so one run can go through the engine in
process (``engine_stepper``), over HTTP or over Zenoh.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reference.scans import Scene, scene_scan
from wayplan.engine import Engine
from wayplan.kinematics import Limits
from wayplan.models import StepRequest
from wayplan.transports import codec
from wayplan_sim import Robot, UnicycleState
from wayplan_sim import drive as sim_drive
from wayplan_sim.unicycle import integrate

Stepper = Callable[[dict[str, Any]], dict[str, Any]]

ROBOT = {
    "radius": 0.2,
    "max_linear_speed": 0.5,
    "max_angular_speed": 1.5,
    "max_linear_accel": 1.0,
    "max_angular_accel": 3.0,
}
FINAL = ("GOAL_REACHED", "UNREACHABLE", "LOCAL_MINIMUM")


def engine_stepper(engine: Engine) -> Stepper:
    def step(body: dict[str, Any]) -> dict[str, Any]:
        return engine.step(codec.decode(StepRequest, body)).model_dump(mode="json")

    return step


@dataclass
class Run:
    poses: list[tuple[float, float, float]]
    replies: list[dict[str, Any]] = field(default_factory=list)
    min_clearance: float = math.inf  # least gap between the robot's body and an obstacle

    @property
    def status(self) -> str:
        return self.replies[-1]["status"]

    @property
    def length(self) -> float:
        xy = np.asarray(self.poses)[:, :2]
        return float(np.hypot(*np.diff(xy, axis=0).T).sum())

    def events(self, name: str) -> list[int]:
        """The steps whose reply carries the event ``name``."""
        return [i for i, r in enumerate(self.replies) if name in r["events"]]


def drive(
    step: Stepper,
    scene: Scene,
    start: tuple[float, float, float],
    goal: tuple[float, float],
    *,
    avoider: str,
    options: dict[str, Any] | None = None,
    robot: dict[str, float] | None = None,
    dt: float = 0.1,
    max_steps: int = 3000,
    range_max: float = 10.0,
    substeps: int = 4,
) -> Run:
    """Step the avoider from ``start`` until a final status or ``max_steps``. The robot
    may reverse (within its speed limit); its clearance is checked at ``substeps``
    points along every arc, so a body that cuts through an obstacle between two steps
    is seen."""
    robot = robot or ROBOT
    limits = Limits(
        robot["max_linear_speed"],
        robot["max_angular_speed"],
        robot["max_linear_accel"],
        robot["max_angular_accel"],
    )
    run = sim_drive(
        step,
        None,
        UnicycleState(*start),
        goal,
        Robot(robot["radius"], limits),
        dt=dt,
        max_ticks=max_steps,
        avoider=avoider,
        options=options,
        scanner=lambda pose: scene_scan(scene, *pose, range_max=range_max),
    )
    out = Run(run.poses, [dict(tick.reply) for tick in run.ticks])
    # Each arc: from one state, at the velocity the next one reached (the command).
    for before, after in itertools.pairwise(run.states):
        for k in range(1, substeps + 1):
            x, y, _ = integrate(
                before.x, before.y, before.yaw, after.v, after.omega, dt * k / substeps
            )
            out.min_clearance = min(out.min_clearance, scene.clearance(x, y) - robot["radius"])
    return out
