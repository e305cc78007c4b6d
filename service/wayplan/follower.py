"""The path follower: Regulated Pure Pursuit turned into velocity commands.

Two uses of one decision (:mod:`wayplan.kernels.follow`): a single stateless step
(the ``follow`` avoider), and the whole run a plan's ``commands`` predict, simulated on
the plan's grid at the control rate and collision-checked as it goes. No wire or web
types here: limits and options come in as plain values, arrays go out.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from wayplan.grid import LETHAL
from wayplan.kernels import follow as kernel
from wayplan.planners.base import GridProblem

OUTCOMES = {
    kernel.ROLLOUT_REACHED: "REACHED",
    kernel.ROLLOUT_COLLISION: "COLLISION_PREDICTED",
    kernel.ROLLOUT_OUT_OF_TIME: "OUT_OF_TIME",
}
MODES = {
    kernel.FOLLOWING: "FOLLOWING",
    kernel.ROTATING: "ROTATING_TO_HEADING",
    kernel.ALIGNING: "ALIGNING_TO_GOAL",
    kernel.REACHED: "GOAL_REACHED",
}
LIMIT_NAMES = frozenset(
    (
        "max_linear_speed",
        "min_linear_speed",
        "max_angular_speed",
        "max_linear_accel",
        "max_angular_accel",
    )
)
# A step has no map: its clearance comes from the scan.
_NO_MAP = np.zeros((0, 0), dtype=np.uint8)
_NO_FRAME = np.array([0.0, 0.0, 1.0, 0.0, 1.0])
# Ticks per kernel call between two calls of ``check``: milliseconds of work.
_TICKS_PER_SLICE = 512
# Slack in the default run time: turning in place at the start and at the goal.
_DEFAULT_DURATION_MARGIN_S = 30.0


@dataclass(frozen=True, slots=True)
class FollowerParams:
    """The robot and the follower's tuning, SI (see ``models.FollowerOptions``)."""

    max_linear_speed: float
    min_linear_speed: float
    max_angular_speed: float
    max_linear_accel: float
    max_angular_accel: float
    lookahead_time_s: float
    min_lookahead_m: float
    max_lookahead_m: float
    min_turning_radius_m: float
    slowdown_distance_m: float
    approach_distance_m: float
    min_approach_speed: float
    rotate_to_heading_angle: float
    xy_goal_tolerance: float
    yaw_goal_tolerance: float
    radius: float = 0.0

    @classmethod
    def of(cls, limits: Mapping[str, float], options: object, radius: float) -> FollowerParams:
        """From the five limits by name (``LIMIT_NAMES``) and an object with the
        follower's options (``models.FollowerOptions``)."""
        values = {
            name: float(limits[name] if name in LIMIT_NAMES else getattr(options, name))
            for name in cls.__slots__
            if name != "radius"
        }
        return cls(**values, radius=float(radius))

    def vector(self) -> np.ndarray:
        out = np.empty(kernel.N_PARAMS)
        out[kernel.MAX_V] = self.max_linear_speed
        out[kernel.MIN_V] = min(self.min_linear_speed, self.max_linear_speed)
        out[kernel.MAX_W] = self.max_angular_speed
        out[kernel.ACC_V] = self.max_linear_accel
        out[kernel.ACC_W] = self.max_angular_accel
        out[kernel.LOOKAHEAD_TIME] = self.lookahead_time_s
        out[kernel.MIN_LOOKAHEAD] = self.min_lookahead_m
        out[kernel.MAX_LOOKAHEAD] = self.max_lookahead_m
        out[kernel.MIN_TURNING_RADIUS] = self.min_turning_radius_m
        out[kernel.SLOWDOWN_DISTANCE] = self.slowdown_distance_m
        out[kernel.APPROACH_DISTANCE] = self.approach_distance_m
        out[kernel.MIN_APPROACH_V] = self.min_approach_speed
        out[kernel.ROTATE_TO_HEADING_ANGLE] = self.rotate_to_heading_angle
        out[kernel.XY_TOLERANCE] = self.xy_goal_tolerance
        out[kernel.YAW_TOLERANCE] = self.yaw_goal_tolerance
        out[kernel.RADIUS] = self.radius
        return out


@dataclass(frozen=True, slots=True)
class Track:
    """A path ready to follow: ``(n, 3)`` ``[x, y, yaw]`` and its cumulative length."""

    path: np.ndarray
    cum: np.ndarray

    @classmethod
    def of(cls, poses: np.ndarray) -> Track:
        path = np.ascontiguousarray(np.asarray(poses, dtype=np.float64).reshape(-1, 3))
        if len(path) == 0:
            raise ValueError("a path to follow needs at least one pose")
        cum = np.empty(len(path))
        kernel.path_lengths(path, cum)
        return cls(path, cum)

    @property
    def length(self) -> float:
        return float(self.cum[-1])


@dataclass(frozen=True, slots=True)
class Decision:
    linear: float  # wanted, before the acceleration limits
    angular: float
    index: int  # the tracked segment
    mode: str

    @property
    def reached(self) -> bool:
        return self.mode == MODES[kernel.REACHED]

    @property
    def rotating(self) -> bool:
        return self.mode == MODES[kernel.ROTATING]


def decide(
    track: Track,
    index: int,
    pose: tuple[float, float, float],
    speed: float,
    clearance: float,
    goal_yaw: float | None,
    params: FollowerParams,
    *,
    rotating: bool = False,
) -> Decision:
    """One follower decision from ``pose`` at forward ``speed``, tracking from segment
    ``index``; ``clearance``: metres from the robot's edge to the nearest obstacle;
    ``rotating``: the last decision turned in place (it goes on until aligned)."""
    v, w, index, mode = kernel.pursue(
        track.path,
        track.cum,
        int(index),
        float(pose[0]),
        float(pose[1]),
        float(pose[2]),
        float(speed),
        float(clearance),
        0.0 if goal_yaw is None else float(goal_yaw),
        goal_yaw is not None,
        params.vector(),
        _NO_MAP,
        _NO_FRAME,
        rotating,
    )
    return Decision(float(v), float(w), int(index), MODES[int(mode)])


@dataclass(frozen=True, slots=True)
class Rollout:
    commands: np.ndarray  # (n, 3) [t, v, w]
    trajectory: np.ndarray  # (n + 1, 4) [t, x, y, yaw]
    outcome: str  # OUTCOMES
    rate_hz: float
    compute_time_ms: float

    @property
    def collision(self) -> np.ndarray | None:
        """``[t, x, y, yaw]`` of the first colliding pose, if the run hit something."""
        return self.trajectory[-1] if self.outcome == "COLLISION_PREDICTED" else None

    @property
    def duration_s(self) -> float:
        return float(self.commands[-1, 0]) if len(self.commands) else 0.0

    @property
    def length_m(self) -> float:
        steps = np.diff(self.trajectory[:, 1:3], axis=0)
        return float(np.hypot(steps[:, 0], steps[:, 1]).sum())


def default_duration_s(track: Track, params: FollowerParams) -> float:
    """Time to drive the whole path at the slowest speed the follower drives at (the
    minimum speed, or the approach speed without one), with slack: slowing near
    obstacles may hold the robot at that speed all the way."""
    slowest = max(params.min_linear_speed, params.min_approach_speed)
    slowest = min(slowest, params.max_linear_speed)
    return 1.5 * track.length / slowest + _DEFAULT_DURATION_MARGIN_S


def rollout_on_grid(
    problem: GridProblem,
    poses: np.ndarray,
    params: FollowerParams,
    *,
    rate_hz: float,
    max_duration_s: float | None,
    start_yaw: float | None,
    goal_yaw: float | None,
    max_ticks: int,
    check: Callable[[], None] | None = None,
) -> Rollout:
    """The robot, standing still at ``poses[0]`` (facing ``start_yaw``, else along the
    path), follows ``poses`` on ``problem``'s grid: its centre may only be on traversable
    cells (the inflated grid), and it slows near lethal ones. At most ``max_ticks``
    commands; ``check`` is called between slices of ticks and may raise (a deadline)."""
    started = time.perf_counter()
    track = Track.of(poses)
    dt = 1.0 / rate_hz
    duration = max_duration_s if max_duration_s is not None else default_duration_s(track, params)
    ticks = max(1, min(max_ticks, math.ceil(duration * rate_hz)))
    grid = problem.grid
    frame = np.array(
        [
            grid.origin.x,
            grid.origin.y,
            math.cos(grid.origin.yaw),
            math.sin(grid.origin.yaw),
            grid.resolution,
        ]
    )
    blocked = np.ascontiguousarray(~problem.traversable).view(np.uint8)
    lethal = (grid.cost == LETHAL).view(np.uint8)
    commands = np.empty((ticks, 3))
    trajectory = np.empty((ticks + 1, 4))
    state = np.zeros(kernel.N_STATE)
    state[kernel.S_X], state[kernel.S_Y], state[kernel.S_YAW] = track.path[0]
    if start_yaw is not None:
        state[kernel.S_YAW] = float(start_yaw)
    state[kernel.S_MODE] = kernel.FOLLOWING
    vector = params.vector()
    count, outcome = 0, kernel.ROLLOUT_RUNNING
    while outcome == kernel.ROLLOUT_RUNNING:
        if check is not None:
            check()
        count, outcome = kernel.rollout(
            track.path,
            track.cum,
            state,
            0.0 if goal_yaw is None else float(goal_yaw),
            goal_yaw is not None,
            vector,
            dt,
            blocked,
            lethal,
            frame,
            commands,
            trajectory,
            count,
            count + _TICKS_PER_SLICE,
        )
    return Rollout(
        commands[:count].copy(),
        trajectory[: count + 1].copy(),
        OUTCOMES[int(outcome)],
        rate_hz,
        (time.perf_counter() - started) * 1000.0,
    )


def scan_clearance(hits: np.ndarray, radius: float) -> float:
    """Metres from the robot's edge to the nearest scan return (``inf``: none)."""
    if len(hits) == 0:
        return math.inf
    return float(np.hypot(hits[:, 0], hits[:, 1]).min()) - radius
