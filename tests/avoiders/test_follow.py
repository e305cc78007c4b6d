"""The path follower (Regulated Pure Pursuit): single decisions against the pure pursuit
geometry (κ = 2y / (x² + y²) to the lookahead point), the ``follow`` avoider's tracked
index in its state, and plans' commands: within the robot's limits, reproduced by an
independent unicycle, collision-free by an exact disc check sampled densely along every
arc, and COLLISION_PREDICTED with the first colliding pose for a robot that cannot
turn in time."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference.scans import empty
from reference.support import memory_of
from scipy import ndimage
from transports.conftest import shared_data_dir

from wayplan import maps
from wayplan.engine import Engine
from wayplan.errors import PlanStatus
from wayplan.follower import FollowerParams, Track, decide
from wayplan.grid import LETHAL, UNKNOWN, Grid
from wayplan.maps.files import load_map_file
from wayplan.models import FollowerOptions, MovingAIMap, PlanRequest, StepRequest
from wayplan.settings import WayplanSettings
from wayplan.transports import codec
from wayplan_sim import Limits, Robot, UnicycleState, collides, drive
from wayplan_sim.unicycle import integrate

LIMITS = {
    "max_linear_speed": 0.5,
    "min_linear_speed": 0.1,
    "max_angular_speed": 1.5,
    "max_linear_accel": 1.0,
    "max_angular_accel": 3.0,
}
OPTIONS = FollowerOptions()
EPS = 1e-9


def params(radius: float = 0.1, **limits: float) -> FollowerParams:
    return FollowerParams.of({**LIMITS, **limits}, OPTIONS, radius)


def lookahead(speed: float) -> float:
    """The lookahead distance at ``speed`` (the follower's rule, restated)."""
    return min(max(abs(speed) * OPTIONS.lookahead_time_s, OPTIONS.min_lookahead_m),
               OPTIONS.max_lookahead_m)  # fmt: skip


def ray(x: float, y: float, heading: float, length: float = 5.0, step: float = 0.05):
    """A straight path from (x, y) along ``heading``."""
    s = np.arange(0.0, length + step / 2, step)
    return Track.of(np.column_stack([x + s * math.cos(heading), y + s * math.sin(heading),
                                     np.full_like(s, heading)]))  # fmt: skip


# ------------------------------------------------------------ one decision


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-50, 50),
    y=st.floats(-50, 50),
    yaw=st.floats(-math.pi, math.pi),
    speed=st.floats(0.0, 0.5),
)
def test_a_lookahead_point_straight_ahead_gives_no_turn(x, y, yaw, speed) -> None:
    decision = decide(ray(x, y, yaw), 0, (x, y, yaw), speed, math.inf, None, params())
    assert decision.mode == "FOLLOWING"
    assert abs(decision.angular) <= 1e-9
    assert decision.linear > 0


@settings(max_examples=80, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi),
    side=st.floats(0.05, 0.75),  # below the 0.785 rad that turns the robot in place
    sign=st.sampled_from([-1.0, 1.0]),
    speed=st.floats(0.0, 0.5),
)
def test_the_turn_follows_the_side_of_the_lookahead_point(yaw, side, sign, speed) -> None:
    """A straight path from the robot at ``sign * side`` off its heading: the lookahead
    point is on that ray at the lookahead distance L, so κ = 2y / L² = 2 sin(φ) / L."""
    phi = sign * side
    decision = decide(ray(1.0, 2.0, yaw + phi), 0, (1.0, 2.0, yaw), speed, math.inf, None, params())
    assert decision.mode == "FOLLOWING"
    assert math.copysign(1.0, decision.angular) == sign
    kappa = 2.0 * math.sin(phi) / lookahead(speed)
    assert decision.angular == pytest.approx(decision.linear * kappa, rel=1e-6, abs=1e-9)


def _random_track(draw_points: list[tuple[float, float]]) -> Track:
    xy = np.array(draw_points, dtype=float)
    return Track.of(np.column_stack([xy, np.zeros(len(xy))]))


@settings(max_examples=100, deadline=None)
@given(
    points=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=12),
    pose=st.tuples(st.floats(-6, 6), st.floats(-6, 6), st.floats(-math.pi, math.pi)),
    speed=st.floats(-1.0, 2.0),
    clearance=st.one_of(st.just(math.inf), st.floats(-1.0, 2.0)),
    index=st.integers(0, 20),
    goal_yaw=st.one_of(st.none(), st.floats(-math.pi, math.pi)),
)
def test_no_decision_exceeds_the_limits(points, pose, speed, clearance, index, goal_yaw) -> None:
    p = params()
    decision = decide(_random_track(points), index, pose, speed, clearance, goal_yaw, p)
    assert 0.0 <= decision.linear <= p.max_linear_speed + EPS
    assert abs(decision.angular) <= p.max_angular_speed + EPS
    assert 0 <= decision.index < max(1, len(points) - 1)


def arc(radius: float, turn: float, *, left: bool = True, step: float = 0.005) -> Track:
    """A path from the origin heading +x that curves round a circle of ``radius``."""
    a = np.arange(0.0, turn, step / radius)
    sign = 1.0 if left else -1.0
    xy = np.column_stack([radius * np.sin(a), sign * radius * (1 - np.cos(a))])
    return Track.of(np.column_stack([xy, sign * a]))


@pytest.mark.parametrize("left", [True, False])
def test_the_speed_drops_on_a_tight_turn(left: bool) -> None:
    """On a circle through the robot, tangent to its heading, the pursuit curvature is
    the circle's (1 / R): on R = 0.5 m, tighter than the 0.9 m of min_turning_radius_m,
    the speed is scaled by R / 0.9, against the full speed on a straight path."""
    p = params()
    # At 0.2 m/s the lookahead is 0.3 m: the point on the arc is 17° off the heading.
    straight = decide(ray(0.0, 0.0, 0.0), 0, (0.0, 0.0, 0.0), 0.2, math.inf, None, p)
    radius = 0.5
    turn = decide(arc(radius, 3.0, left=left), 0, (0.0, 0.0, 0.0), 0.2, math.inf, None, p)
    assert straight.linear == pytest.approx(p.max_linear_speed)
    assert turn.mode == "FOLLOWING"
    assert turn.linear == pytest.approx(p.max_linear_speed * radius / p.min_turning_radius_m,
                                        rel=1e-3)  # fmt: skip
    assert turn.linear < straight.linear
    assert turn.angular == pytest.approx((1 if left else -1) * turn.linear / radius, rel=1e-3)


def test_the_speed_drops_near_obstacles() -> None:
    p = params()
    free = decide(ray(0.0, 0.0, 0.0), 0, (0.0, 0.0, 0.0), 0.5, math.inf, None, p)
    near = decide(ray(0.0, 0.0, 0.0), 0, (0.0, 0.0, 0.0), 0.5, 0.25, None, p)
    assert near.linear == pytest.approx(free.linear * 0.25 / OPTIONS.slowdown_distance_m)


@pytest.mark.parametrize(("heading", "turn"), [(math.pi, None), (2.0, 1.0), (-2.0, -1.0)])
def test_a_large_heading_error_turns_in_place(heading: float, turn: float | None) -> None:
    """The path leaves the robot ``heading`` rad off its yaw: beyond 0.785 rad it stops
    and turns toward it (either way round when it is right behind)."""
    decision = decide(ray(0.0, 0.0, heading), 0, (0.0, 0.0, 0.0), 0.0, math.inf, None, params())
    assert decision.mode == "ROTATING_TO_HEADING"
    assert decision.linear == 0.0
    assert decision.angular != 0.0
    if turn is not None:
        assert math.copysign(1.0, decision.angular) == turn
    assert abs(decision.angular) <= LIMITS["max_angular_speed"]


@pytest.mark.parametrize(
    ("goal_yaw", "mode", "turn"),
    [
        (1.0, "ALIGNING_TO_GOAL", 1.0),
        (-1.0, "ALIGNING_TO_GOAL", -1.0),
        (0.2, "GOAL_REACHED", 0.0),  # within the 0.25 rad yaw tolerance
        (None, "GOAL_REACHED", 0.0),
    ],
)
def test_at_the_goal_it_turns_to_the_goal_yaw(goal_yaw, mode: str, turn: float) -> None:
    track = ray(0.0, 0.0, 0.0, length=2.0)
    at_goal = (2.0 - 0.05, 0.0, 0.0)  # within the 0.1 m xy tolerance of the path's end
    decision = decide(track, len(track.path) - 2, at_goal, 0.0, math.inf, goal_yaw, params())
    assert decision.mode == mode
    assert decision.linear == 0.0
    assert math.copysign(1.0, decision.angular) == turn if turn else decision.angular == 0.0
    outside = decide(track, 0, (1.5, 0.0, 0.0), 0.0, math.inf, goal_yaw, params())
    assert outside.mode == "FOLLOWING"  # not at the goal: no yaw turn yet


# ------------------------------------------------------------ the follow avoider


@pytest.fixture(scope="module")
def engine() -> Engine:
    return Engine(WayplanSettings(zenoh_enabled=False, state_key="follow-key-0123456789"))


def test_the_state_carries_the_tracked_index_forward(engine: Engine) -> None:
    """The follow avoider, stepped in the loop along an S-shaped path, tracks a segment
    that only moves forward, reaches the path's end and says GOAL_REACHED once."""
    s = np.linspace(0.0, 4.0 * math.pi, 400)
    xy = np.column_stack([s * 0.5, 0.8 * np.sin(s / 2.0)])
    yaw = np.arctan2(np.gradient(xy[:, 1]), np.gradient(xy[:, 0]))
    path = [{"x": x, "y": y, "yaw": a} for (x, y), a in zip(xy.tolist(), yaw.tolist(), strict=True)]
    goal = tuple(xy[-1])
    robot = Robot(0.1, Limits(0.5, 1.5, 1.0, 3.0, min_linear_speed=0.0))
    run = drive(
        lambda body: engine.step(codec.decode(StepRequest, body)),
        None,
        UnicycleState(0.0, 0.0, float(yaw[0])),
        goal,
        robot,
        avoider="follow",
        path=path,
        scanner=lambda pose: empty(),
        max_ticks=600,
    )
    assert run.status == "GOAL_REACHED", (run.status, run.final)
    indices = [memory_of(tick.reply["state"])["index"] for tick in run.ticks]
    assert all(b >= a for a, b in itertools.pairwise(indices))
    assert indices[0] == 0 and indices[-1] >= len(path) - 10
    assert len(set(indices)) > 50
    assert [t.events for t in run.ticks].count(("GOAL_REACHED",)) == 1
    assert math.dist((run.final.x, run.final.y), goal) <= OPTIONS.xy_goal_tolerance


# ------------------------------------------------------------ plans' commands

SANDBOX = shared_data_dir() / "rosmaps" / "tb3_sandbox.yaml"
ARENA = shared_data_dir() / "movingai" / "arena.map"


def _plan(engine: Engine, spec: Any, start, goal, radius: float, **commands: float):
    return engine.plan(
        PlanRequest.model_validate(
            {
                "map": spec.model_dump(mode="json"),
                "start": dict(zip(("x", "y", "yaw"), start, strict=False)),
                "goal": dict(zip(("x", "y", "yaw"), goal, strict=False)),
                "robot": {"radius": radius},
                "commands": {**LIMITS, **commands},
                # The first rollout may compile its kernel (no cache yet) on a busy machine.
                "deadline_ms": 60_000,
            }
        )
    )


def _arena_spec() -> MovingAIMap:
    # At 0.1 m a cell the 49 x 49 arena is a 4.9 m room: the robot's speeds fit it.
    return MovingAIMap(kind="movingai", text=Path(ARENA).read_text(), resolution=0.1)


CASES = {
    # Across the sandbox's pillars, with a yaw to turn to at the goal.
    "tb3_sandbox": (lambda: load_map_file(SANDBOX), (-1.9, -0.5, 0.0), (0.5, 0.5, 1.57), 0.15),
    # Corner to corner, cells (5, 5) to (44, 44), round the pillar blocks on the diagonal
    # (the scenario files' ends are too close to walls for a body of this radius).
    "arena": (_arena_spec, (0.55, 0.55, 0.0), (4.45, 4.45), 0.25),
}


def _dense_poses(commands: np.ndarray, trajectory: np.ndarray, spacing: float) -> np.ndarray:
    """Points along every commanded arc, at most ``spacing`` apart, from each pose."""
    out = []
    dt = float(trajectory[1, 0] - trajectory[0, 0])
    for (_, v, w), (_, x, y, yaw) in zip(commands, trajectory[:-1], strict=True):
        parts = max(1, math.ceil(abs(v) * dt / spacing))
        out.extend(integrate(x, y, yaw, v, w, dt * k / parts) for k in range(parts + 1))
    return np.array(out)


@pytest.mark.parametrize("case", sorted(CASES))
def test_plan_commands_are_within_limits_and_collision_free(engine: Engine, case: str) -> None:
    load, start, goal, radius = CASES[case]
    spec = load()
    result = _plan(engine, spec, start, goal, radius)
    assert result.status is PlanStatus.SUCCEEDED, result.message
    sequence = result.commands
    assert sequence.outcome == "REACHED"
    commands, trajectory = sequence.commands.array, sequence.trajectory.array
    dt = 1.0 / sequence.rate_hz
    v, w = commands[:, 1], commands[:, 2]
    assert (v >= 0).all() and (v <= LIMITS["max_linear_speed"] + EPS).all()
    assert (np.abs(w) <= LIMITS["max_angular_speed"] + EPS).all()
    assert (np.abs(np.diff(v, prepend=0.0)) <= LIMITS["max_linear_accel"] * dt + 1e-9).all()
    assert (np.abs(np.diff(w, prepend=0.0)) <= LIMITS["max_angular_accel"] * dt + 1e-9).all()
    assert np.allclose(np.diff(commands[:, 0]), dt)
    # The trajectory is what these commands drive: an independent exact unicycle, a
    # step from each reported pose (both are on the result's 1 µm / 1 µrad grid).
    for (_, cv, cw), before, after in zip(commands, trajectory[:-1], trajectory[1:], strict=True):
        x, y, _ = integrate(*before[1:], cv, cw, dt)
        assert math.dist((x, y), after[1:3]) <= 3e-6
    assert math.dist(trajectory[-1, 1:3], goal[:2]) <= OPTIONS.xy_goal_tolerance
    if len(goal) == 3:
        error = math.remainder(trajectory[-1, 3] - goal[2], 2 * math.pi)
        assert abs(error) <= OPTIONS.yaw_goal_tolerance
    # Collision-free: the service keeps the centre on cells whose centre is farther than
    # the radius from every lethal cell's centre, so a disc √2 cells smaller never
    # touches a lethal (or unknown) cell's square, checked exactly every 1 cm.
    grid = maps.decode_map(spec, max_cells=10**7)
    body = radius - math.sqrt(2) * grid.resolution
    dense = _dense_poses(commands, trajectory, 0.01)
    hits = [p for p in dense if collides(grid, tuple(p), radius=body)]
    assert not hits, f"{len(hits)} of {len(dense)} poses collide, the first at {hits[0]}"


def _blocked_for(grid: Grid, radius: float) -> np.ndarray:
    """Independently of the service: cells a centre may not be on, for ``radius`` —
    lethal and unknown ones, and those whose centre is within ``radius`` of a lethal
    cell's centre (scipy's exact Euclidean distance transform)."""
    lethal = grid.cost == LETHAL
    distance = ndimage.distance_transform_edt(~lethal) * grid.resolution
    return lethal | (grid.cost == UNKNOWN) | (distance <= radius + 1e-9)


def test_a_robot_that_cannot_turn_in_time_collides_at_the_first_blocked_pose(
    engine: Engine,
) -> None:
    """At 1 m/s with 0.05 rad/s² of angular acceleration the robot cannot take the turn
    between the sandbox's pillars that a standard robot follows (REACHED on the same
    path): COLLISION_PREDICTED, with the first pose whose centre is on a blocked cell."""
    spec = load_map_file(SANDBOX)
    start, goal, radius = (-1.9, -0.5, 0.0), (0.5, 0.5), 0.15
    assert _plan(engine, spec, start, goal, radius).commands.outcome == "REACHED"
    heavy = _plan(
        engine, spec, start, goal, radius,
        max_linear_speed=1.0, max_linear_accel=0.05, max_angular_accel=0.05,
    )  # fmt: skip
    assert heavy.status is PlanStatus.COLLISION_PREDICTED
    sequence = heavy.commands
    assert sequence.outcome == "COLLISION_PREDICTED"
    hit = sequence.collision
    trajectory = sequence.trajectory.array
    assert (hit.t, hit.x, hit.y, hit.yaw) == tuple(trajectory[-1])
    assert f"({hit.x:.3f}, {hit.y:.3f})" in heavy.message
    grid = maps.decode_map(spec, max_cells=10**7)
    blocked = _blocked_for(grid, radius)

    def on_blocked(x: float, y: float) -> bool:
        cx, cy = grid.world_to_cell(x, y)
        return bool(blocked[cy, cx])

    assert on_blocked(hit.x, hit.y)
    assert not any(on_blocked(x, y) for _, x, y, _ in trajectory[:-1])
    # It broke off mid-way, far from the goal.
    assert math.dist((hit.x, hit.y), goal) > 0.5
