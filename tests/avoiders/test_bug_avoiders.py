"""Bug1, Bug2 and Tangent Bug on the step API: boundary following on exact scans of
scenes, the memory carried in the state, the leave and unreachable rules, and closed-loop
runs of a unicycle through the engine (tests/reference/closed_loop.py)."""

from __future__ import annotations

import base64
import itertools
import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from reference.closed_loop import ROBOT, Run, drive, engine_stepper
from reference.scans import (
    BEAMS,
    INCREMENT,
    Scene,
    empty,
    polygon_walls,
    ring_walls,
    scene_scan,
    wall_ahead,
)
from reference.support import memory_of

from wayplan.avoiders import registry
from wayplan.avoiders.base import Scan, StepInput
from wayplan.avoiders.geometry import free_length, range_discontinuities, stretch_labels
from wayplan.engine import Engine
from wayplan.errors import InvalidState, StepStatus
from wayplan.kinematics import Limits
from wayplan.models import StepRequest
from wayplan.settings import WayplanSettings
from wayplan.transports import codec

BUGS = ("bug1", "bug2", "tangent_bug")
HANDS = ("left", "right")
TOLERANCE = 0.1  # the default goal_tolerance
D_FOLLOW = ROBOT["radius"] + 0.3  # radius + the default follow_clearance
LIMITS = Limits(0.5, 1.5, 1.0, 3.0, min_linear_speed=0.0)


@pytest.fixture(scope="module")
def engine() -> Engine:
    return Engine(WayplanSettings(zenoh_enabled=False, state_key="test-key-0123456789"))


def step(engine: Engine, **fields: Any):
    body = {"pose": {"x": 0, "y": 0, "yaw": 0}, "goal": {"x": 5, "y": 0}, "robot": ROBOT}
    return engine.step(codec.decode(StepRequest, {**body, **fields}))


def scan_input(scene: Scene, x: float, y: float, yaw: float) -> Scan:
    raw = scene_scan(scene, x, y, yaw)
    ranges = np.array([math.inf if r == "inf" else r for r in raw["ranges"]])
    return Scan(raw["angle_min"] + INCREMENT * np.arange(BEAMS), ranges, raw["range_max"])


def beside_wall(offset: float, side: int = 1) -> dict[str, Any]:
    """A long wall parallel to the robot's heading, ``offset`` m to its left (side 1) or
    right (side -1)."""
    return scene_scan(Scene.of(walls=[[-5, side * offset, 5, side * offset]]), 0, 0, 0)


# ------------------------------------------------------------ the scene scan model


def test_the_scene_model_agrees_with_the_flat_wall_builder() -> None:
    scene = Scene.of(walls=[[1.5, -20, 1.5, 20]])
    ours = np.array([math.inf if r == "inf" else r for r in scene_scan(scene, 0, 0, 0)["ranges"]])
    theirs = np.array([math.inf if r == "inf" else r for r in wall_ahead(1.5, 30)["ranges"]])
    seen = np.isfinite(theirs)
    np.testing.assert_allclose(ours[seen], theirs[seen], rtol=1e-12)


def test_the_scene_model_casts_a_disc_exactly() -> None:
    scene = Scene.of(discs=[[3.0, 0.0, 1.0]])
    ranges = scene.cast(0.0, 0.0, np.array([0.0, math.asin(1 / 3) - 1e-9, 0.5, math.pi]))
    assert ranges[0] == pytest.approx(2.0)
    assert ranges[1] == pytest.approx(math.sqrt(8.0), abs=1e-3)  # grazing: the tangent
    assert math.isinf(ranges[2]) and math.isinf(ranges[3])


# ------------------------------------------------------------ scan geometry


def test_tangent_points_are_the_silhouette_of_a_disc() -> None:
    """Kamon et al.'s O_i for one disc: the two tangent points, at ±asin(R/L) from its
    centre (to the beam), on its surface, each marked with its free side."""
    points, side = range_discontinuities(
        scan_input(Scene.of(discs=[[3.0, 0.0, 1.0]]), 0, 0, 0), 0.5
    )
    assert len(points) == 2
    bearing = np.arctan2(points[:, 1], points[:, 0])
    order = np.argsort(bearing)
    edge = math.asin(1 / 3)
    np.testing.assert_allclose(bearing[order], [-edge, edge], atol=math.radians(1.01))
    np.testing.assert_allclose(np.hypot(points[:, 0] - 3.0, points[:, 1]), 1.0, atol=1e-9)
    assert list(side[order]) == [-1, 1]


def test_a_range_jump_between_two_obstacles_is_a_tangent_point() -> None:
    near = [[2.0, -0.5, 2.0, 0.0]]  # a short wall ahead-right, with a far wall behind it
    far = [[6.0, -3.0, 6.0, 3.0]]
    points, side = range_discontinuities(scan_input(Scene.of(walls=near + far), 0, 0, 0), 0.5)
    at_near = np.isclose(points[:, 0], 2.0, atol=1e-9)
    assert at_near.sum() == 2  # both ends of the near wall, free toward the far one
    assert sorted(side[at_near]) == [-1, 1]
    at_far = np.isclose(points[:, 0], 6.0, atol=1e-9)
    assert at_far.sum() == 2  # only the far wall's ends: it is continuous behind the near one
    assert np.all(np.abs(points[at_far, 1]) > 2.8)


def test_the_range_max_horizon_makes_tangent_points() -> None:
    wide = Scene.of(walls=[[6.0, -30.0, 6.0, 30.0]])  # its ends lie beyond range_max
    points, side = range_discontinuities(scan_input(wide, 0, 0, 0), 0.5)
    assert len(points) == 2
    np.testing.assert_allclose(np.hypot(*points.T), 10.0, atol=0.2)  # at the horizon
    assert sorted(side) == [-1, 1]


def test_free_length_is_the_first_return_in_the_swept_strip() -> None:
    hits = np.array([[2.0, 0.5], [3.0, 0.0], [1.0, 2.0], [-1.0, 0.0]])
    assert free_length(hits, 0.0, 0.4, 10.0) == 3.0
    assert free_length(hits, 0.0, 0.6, 10.0) == 2.0
    assert free_length(hits, 0.0, 0.4, 2.5) == 2.5  # nothing before the limit
    assert free_length(hits, math.pi / 2, 1.0, 10.0) == pytest.approx(2.0)
    assert free_length(np.zeros((0, 2)), 1.0, 0.3, 4.0) == 4.0


def test_stretches_part_where_the_range_jumps_or_nothing_returns() -> None:
    near = [[2.0, -0.5, 2.0, 0.0]]
    far = [[6.0, -3.0, 6.0, 3.0]]
    scan = scan_input(Scene.of(walls=near + far), 0, 0, 0)
    labels = stretch_labels(scan, 0.5)
    hits = scan.hits
    on_near = np.isclose(hits[:, 0], 2.0)
    assert len(set(labels[on_near])) == 1  # one wall, one stretch
    assert not set(labels[on_near]) & set(labels[~on_near])
    assert len(set(labels[~on_near])) == 2  # the far wall, parted by the near one
    around = stretch_labels(scan_input(Scene.of(walls=ring_walls(0, 0, 1.0)), 0, 0, 0), 0.5)
    assert set(around) == {0}  # a full turn joins across the scan's seam


# ------------------------------------------------------------ modes and commands


@pytest.mark.parametrize("avoider", BUGS)
def test_free_space_drives_at_the_goal(engine: Engine, avoider: str) -> None:
    result = step(engine, avoider=avoider, scan=empty(), velocity={"linear": 0.5, "angular": 0})
    assert result.status is StepStatus.RUNNING and result.mode == "MOTION_TO_GOAL"
    assert result.command.linear.x == pytest.approx(0.5)
    assert result.command.angular.z == pytest.approx(0.0)
    assert result.events == []


def enclosing() -> dict[str, Any]:
    """Returns all round the robot at 0.45 m, closer than the following distance, with no
    range discontinuity: every Bug avoider must start following here."""
    return scene_scan(Scene.of(walls=ring_walls(0.0, 0.0, 0.45, 32)), 0, 0, 0)


@pytest.mark.parametrize("avoider", BUGS)
def test_a_blocked_goal_direction_is_a_hit(engine: Engine, avoider: str) -> None:
    result = step(engine, avoider=avoider, scan=enclosing())
    assert result.mode == "BOUNDARY_FOLLOWING"
    assert result.events == ["HIT"]
    memory = memory_of(result.state)
    assert memory["hits"] == 1 and memory["hit"] == [0.0, 0.0]
    assert memory["hit_d"] == pytest.approx(5.0) and memory["length"] == 0.0


@pytest.mark.parametrize("avoider", ["bug1", "bug2"])
def test_bug1_and_bug2_hit_a_wall_ahead(engine: Engine, avoider: str) -> None:
    result = step(engine, avoider=avoider, scan=wall_ahead(0.45, 80))
    assert result.events == ["HIT"] and result.mode == "BOUNDARY_FOLLOWING"


def test_tangent_bug_heads_for_a_tangent_point_instead() -> None:
    """Tangent Bug does not follow a wall it can see the end of: it drives past the end
    (the tangent point of the least d(x,O) + d(O,goal)), here the one at +80°."""
    spec = registry.get("tangent_bug")
    wall = Scene.of(walls=[[0.45, -3.0, 0.45, 0.5]])  # ends at ±80° or so; +end nearer the goal
    inp = StepInput(0, 0, 0, 5.0, 1.0, None, scan_input(wall, 0, 0, 0), 0.2, LIMITS, 0, 0, 0.1)
    out = spec.step(inp, spec.parse_options({}), {})
    assert out.mode == "MOTION_TO_GOAL" and out.events == []
    assert out.angular > 0  # toward the end at y = +0.5


@pytest.mark.parametrize("avoider", BUGS)
def test_a_wall_beyond_the_goal_does_not_block_it(engine: Engine, avoider: str) -> None:
    result = step(engine, avoider=avoider, goal={"x": 0.3, "y": 0.0}, scan=wall_ahead(0.6, 80))
    assert result.mode == "MOTION_TO_GOAL" and result.events == []


def follow(engine: Engine, avoider: str, scan: dict[str, Any], hand: str, goal: tuple, pose: tuple):
    """One boundary-following step: the robot met the boundary at the origin, 5 m from
    ``goal``, and now stands at ``pose`` (x, y), 6 m from it, so no leave rule can fire
    where the goal direction is blocked."""
    to = {"x": goal[0], "y": goal[1]}
    hit = step(engine, avoider=avoider, scan=enclosing(), goal=to, options={"hand": hand})
    assert hit.mode == "BOUNDARY_FOLLOWING"
    return step(
        engine,
        avoider=avoider,
        pose={"x": pose[0], "y": pose[1], "yaw": 0.0},
        goal=to,
        scan=scan,
        state=hit.state,
        options={"hand": hand},
        velocity={"linear": 0.3, "angular": 0.0},
    )


@pytest.mark.parametrize("avoider", BUGS)
@pytest.mark.parametrize(("hand", "side"), [("left", 1), ("right", -1)])
def test_boundary_following_keeps_the_following_distance(
    engine: Engine, avoider: str, hand: str, side: int
) -> None:
    # The goal lies behind the wall the robot follows.
    goal, pose = (0.0, 5.0 * side), (0.0, -1.0 * side)
    along = follow(engine, avoider, beside_wall(D_FOLLOW, side), hand, goal, pose)
    assert along.mode == "BOUNDARY_FOLLOWING" and along.events == []
    assert along.command.linear.x > 0
    assert along.command.angular.z == pytest.approx(0.0, abs=1e-9)
    far = follow(engine, avoider, beside_wall(D_FOLLOW + 0.3, side), hand, goal, pose)
    near = follow(engine, avoider, beside_wall(D_FOLLOW - 0.15, side), hand, goal, pose)
    assert far.mode == near.mode == "BOUNDARY_FOLLOWING"
    assert math.copysign(1, far.command.angular.z) == side  # toward the wall
    assert math.copysign(1, near.command.angular.z) == -side  # away from it


@pytest.mark.parametrize("avoider", BUGS)
@pytest.mark.parametrize(("hand", "turn"), [("left", -1), ("right", 1)])
def test_an_inside_corner_turns_away_from_the_hand(
    engine: Engine, avoider: str, hand: str, turn: int
) -> None:
    result = follow(engine, avoider, wall_ahead(D_FOLLOW, 80), hand, (5.0, 0.0), (-1.0, 0.0))
    assert result.mode == "BOUNDARY_FOLLOWING"
    assert math.copysign(1, result.command.angular.z) == turn


# ------------------------------------------------------------ commands within the limits


@settings(max_examples=150, deadline=None)
@given(
    avoider=st.sampled_from(BUGS),
    hand=st.sampled_from(HANDS),
    x=st.floats(-3, 3),
    y=st.floats(-3, 3),
    yaw=st.floats(-math.pi, math.pi),
    cx=st.floats(-3, 3),
    cy=st.floats(-3, 3),
    r=st.floats(0.1, 2.0),
    following=st.booleans(),
)
def test_the_wanted_command_is_within_the_speed_limits(
    avoider: str,
    hand: str,
    x: float,
    y: float,
    yaw: float,
    cx: float,
    cy: float,
    r: float,
    following: bool,
) -> None:
    """The avoider's own command, before the engine limits it: never faster than the
    robot can go, never backwards."""
    scene = Scene.of(discs=[[cx, cy, r]])
    if scene.clearance(x, y) < ROBOT["radius"]:
        return  # the robot cannot stand there
    spec = registry.get(avoider)
    inp = StepInput(x, y, yaw, 6.0, 1.0, None, scan_input(scene, x, y, yaw), 0.2, LIMITS, 0, 0, 0.1)
    options = spec.parse_options({"hand": hand})
    memory = {}
    if following:  # the same pose, mid-way along a boundary met at the origin
        first = StepInput(
            0, 0, 0, 6.0, 1.0, None, scan_input(scene, 0, 0, 0), 0.2, LIMITS, 0, 0, 0.1
        )
        memory = spec.step(first, options, {}).state
        memory.update(mode="BOUNDARY_FOLLOWING", hit=[0.0, 0.0], last=[0.0, 0.0], best=[0.0, 0.0])
    out = spec.step(inp, options, memory)
    assert 0.0 <= out.linear <= LIMITS.max_linear_speed + 1e-12
    assert abs(out.angular) <= options.heading_gain * math.pi + 1e-9  # finite, bounded
    json.dumps(out.state, allow_nan=False)  # JSON-able without inf or nan


# ------------------------------------------------------------ state


@pytest.mark.parametrize("avoider", BUGS)
def test_a_tampered_state_is_invalid(engine: Engine, avoider: str) -> None:
    token = step(engine, avoider=avoider, scan=enclosing()).state
    version, body, mac = token.split(".")
    memory = json.loads(base64.urlsafe_b64decode(body + "=="))
    memory["s"]["hit_d"] = 0.01  # pretend the hit was next to the goal
    forged = base64.urlsafe_b64encode(json.dumps(memory).encode()).rstrip(b"=").decode()
    with pytest.raises(InvalidState, match="signature"):
        step(engine, avoider=avoider, scan=empty(), state=f"{version}.{forged}.{mac}")


@pytest.mark.parametrize(
    ("made_by", "used_by"),
    [
        ("bug1", "bug2"),
        ("bug2", "tangent_bug"),
        ("tangent_bug", "bug1"),
        ("potential_field", "bug2"),
    ],
)
def test_another_avoiders_state_is_refused(engine: Engine, made_by: str, used_by: str) -> None:
    token = step(engine, avoider=made_by, scan=empty()).state
    with pytest.raises(InvalidState, match=f"belongs to avoider '{made_by}'"):
        step(engine, avoider=used_by, scan=empty(), state=token)


def test_bug2_fixes_its_m_line_at_the_first_step(engine: Engine) -> None:
    first = step(engine, avoider="bug2", pose={"x": 1.0, "y": 2.0, "yaw": 0.0}, scan=empty())
    later = step(
        engine, avoider="bug2", pose={"x": 3.0, "y": 0.5, "yaw": 0}, scan=empty(), state=first.state
    )
    assert memory_of(first.state)["start"] == [1.0, 2.0]
    assert memory_of(later.state)["start"] == [1.0, 2.0]
    assert memory_of(later.state)["goal"] == [5.0, 0.0]


# ------------------------------------------------------------ closed loop


def assert_honest(run: Run, goal: tuple[float, float]) -> None:
    """What every run must show: no collision, GOAL_REACHED only within tolerance of
    the goal (measured on the simulated pose), every command within the speed limits."""
    assert run.min_clearance > 0.0, "the robot touched an obstacle"
    for pose, reply in zip(run.poses, run.replies, strict=False):
        distance = math.dist(pose[:2], goal)
        assert (reply["status"] == "GOAL_REACHED") == (distance <= TOLERANCE)
        assert -1e-12 <= reply["command"]["linear"]["x"] <= ROBOT["max_linear_speed"] + 1e-12
        assert abs(reply["command"]["angular"]["z"]) <= ROBOT["max_angular_speed"] + 1e-12


def hits_and_leaves(run: Run) -> list[float]:
    """The distance to the goal at every HIT and LEAVE, in order."""
    return [
        r["distance_to_goal"] for r in run.replies for e in r["events"] if e in ("HIT", "LEAVE")
    ]


DISC = Scene.of(discs=[[3.0, 0.1, 1.0]])
BOX = Scene.of(walls=polygon_walls([(3, -1), (4, -1), (4, 1), (3, 1)]))
CONVEX = {
    "disc": (DISC, 2 * math.pi * (1.0 + D_FOLLOW)),
    "box": (BOX, 8.0 + 2 * math.pi * D_FOLLOW),
}


@pytest.mark.parametrize("avoider", BUGS)
@pytest.mark.parametrize("hand", HANDS)
@pytest.mark.parametrize("name", sorted(CONVEX))
def test_each_avoider_passes_a_convex_obstacle(
    engine: Engine, avoider: str, hand: str, name: str
) -> None:
    scene, followed_perimeter = CONVEX[name]
    goal = (6.0, 0.0)
    run = drive(
        engine_stepper(engine),
        scene,
        (0.0, 0.0, 0.0),
        goal,
        avoider=avoider,
        options={"hand": hand},
    )
    assert run.status == "GOAL_REACHED", run.replies[-1]["message"]
    assert_honest(run, goal)
    d = 6.0
    assert run.length >= d - TOLERANCE
    if avoider == "bug1":  # Lumelsky & Stepanov: D + 1.5·p, p the boundary followed
        assert run.length <= d + 1.5 * followed_perimeter
        assert run.events("LOOP_CLOSED")
    if avoider == "bug2":  # D + ½·n·p with n = 2 crossings of the m-line
        assert run.length <= d + followed_perimeter
    if avoider != "tangent_bug":
        distances = hits_and_leaves(run)
        assert len(distances) >= 2
        assert all(a > b for a, b in itertools.pairwise(distances))


POCKET = Scene.of(  # a U open toward the start, its bottom across the m-line
    walls=polygon_walls(
        [(3, -1.5), (4.5, -1.5), (4.5, 1.5), (3, 1.5), (3, 1.2), (4.2, 1.2), (4.2, -1.2), (3, -1.2)]
    )
)
# Two discs 0.98 m apart: the robot fits through (MTG's strip is 0.7 m wide), but a
# follower at 0.5 m from both cannot, so it traces round the pair and turns back at the
# gap, passing its anchor the other way (common Bug code calls that a closed loop).
NARROW_GAP = Scene.of(discs=[[4.16, -0.41, 0.92], [1.97, 1.22, 0.83], [6.15, 1.12, 0.39]])


@pytest.mark.parametrize("avoider", BUGS)
@pytest.mark.parametrize("hand", HANDS)
@pytest.mark.parametrize("name", ["pocket", "narrow-gap"])
def test_each_avoider_gets_out_of_a_pocket_and_round_a_narrow_gap(
    engine: Engine, avoider: str, hand: str, name: str
) -> None:
    scene = POCKET if name == "pocket" else NARROW_GAP
    goal = (8.0, 0.0)
    run = drive(
        engine_stepper(engine),
        scene,
        (0.0, 0.0, 0.0),
        goal,
        avoider=avoider,
        options={"hand": hand},
    )
    assert run.status == "GOAL_REACHED", run.replies[-1]["message"]
    assert_honest(run, goal)


@settings(max_examples=10, deadline=None)
@given(
    avoider=st.sampled_from(BUGS),
    hand=st.sampled_from(HANDS),
    seed=st.integers(0, 2**32 - 1),
)
def test_random_scenes_of_well_parted_discs_are_crossed(
    engine: Engine, avoider: str, hand: str, seed: int
) -> None:
    """Three discs at least 1.2 m apart (more than two following distances) between
    start and goal, clear of both."""
    rng = np.random.default_rng(seed)
    discs: list[list[float]] = []
    # Two discs can leave no room for a third: a bounded number of draws, then the
    # example is rejected (an unbounded loop here once hung the suite).
    for _ in range(2000):
        c = [rng.uniform(1.5, 6.5), rng.uniform(-1.5, 1.5), rng.uniform(0.3, 1.0)]
        parted = all(math.dist(c[:2], d[:2]) > c[2] + d[2] + 1.2 for d in discs)
        if parted and math.dist(c[:2], (8, 0)) > c[2] + 0.4 and math.hypot(*c[:2]) > c[2] + 0.4:
            discs.append(c)
            if len(discs) == 3:
                break
    assume(len(discs) == 3)
    goal = (8.0, 0.0)
    run = drive(
        engine_stepper(engine),
        Scene.of(discs=discs),
        (0.0, 0.0, 0.0),
        goal,
        avoider=avoider,
        options={"hand": hand},
    )
    assert run.status == "GOAL_REACHED", (discs, run.replies[-1]["message"])
    assert_honest(run, goal)


def test_tangent_bug_by_default_goes_round_the_way_it_was_passing() -> None:
    """hand auto: the side of the tangent point motion to goal was heading for."""
    run = drive(
        engine_stepper(Engine(WayplanSettings(zenoh_enabled=False, state_key="k" * 20))),
        POCKET,
        (0.0, 0.0, 0.0),
        (8.0, 0.0),
        avoider="tangent_bug",
    )
    assert run.status == "GOAL_REACHED"
    hits = run.events("HIT")
    assert hits
    for i in hits:
        memory = memory_of(run.replies[i]["state"])
        assert memory["hand"] == ("right" if memory["free_side"] > 0 else "left")


@settings(max_examples=12, deadline=None)
@given(
    avoider=st.sampled_from(BUGS),
    hand=st.sampled_from(HANDS),
    cx=st.floats(2.0, 4.0),
    cy=st.floats(-0.8, 0.8),
    r=st.floats(0.3, 1.2),
)
def test_a_random_disc_between_start_and_goal_is_passed(
    engine: Engine, avoider: str, hand: str, cx: float, cy: float, r: float
) -> None:
    goal = (6.5, 0.0)
    run = drive(
        engine_stepper(engine),
        Scene.of(discs=[[cx, cy, r]]),
        (0.0, 0.0, 0.0),
        goal,
        avoider=avoider,
        options={"hand": hand},
    )
    assert run.status == "GOAL_REACHED", run.replies[-1]["message"]
    assert_honest(run, goal)


@pytest.mark.parametrize("goal", [(6.0, 2.0), (-3.0, 4.0), (0.0, -5.0), (8.0, 0.0)])
def test_tangent_bug_in_free_space_drives_a_straight_line(
    engine: Engine, goal: tuple[float, float]
) -> None:
    run = drive(engine_stepper(engine), Scene.of(), (0.0, 0.0, 0.0), goal, avoider="tangent_bug")
    assert run.status == "GOAL_REACHED"
    assert_honest(run, goal)
    d = math.hypot(*goal)
    assert d - TOLERANCE <= run.length <= 1.05 * d


ENCLOSED_STEPS = 1500  # one circuit of the ring is about 13 m, 260 steps at 0.5 m/s


@pytest.mark.parametrize("avoider", BUGS)
@pytest.mark.parametrize("hand", HANDS)
@pytest.mark.parametrize(
    ("start", "goal", "ring"),
    [
        ((0.0, 0.0, 0.0), (6.0, 0.0), (6.0, 0.0, 1.5)),
        ((0.0, 0.0, 0.5), (5.0, 1.0), (0.0, 0.0, 1.5)),
    ],
    ids=["goal-enclosed", "start-enclosed"],
)
def test_an_enclosed_goal_is_unreachable_and_stays_so(
    engine: Engine, avoider: str, hand: str, start: tuple, goal: tuple, ring: tuple
) -> None:
    scene = Scene.of(walls=ring_walls(*ring))
    stepper = engine_stepper(engine)
    options = {"hand": hand}
    run = drive(
        stepper, scene, start, goal, avoider=avoider, options=options, max_steps=ENCLOSED_STEPS
    )
    assert run.status == "UNREACHABLE", (len(run.replies), run.replies[-1]["message"])
    assert run.replies[-1]["message"]
    assert_honest(run, goal)
    assert len(run.events("HIT")) >= 1
    assert run.replies[-1]["command"]["linear"]["x"] <= run.replies[-2]["command"]["linear"]["x"]
    # Final: later steps with that state, from anywhere but the goal, stay UNREACHABLE and
    # ask for a stop (the "goal reached after giving up" of common Bug code).
    state = run.replies[-1]["state"]
    for x, y in [(goal[0] - 3.0, goal[1]), (goal[0] + 0.5, goal[1] + 0.5), (-4.0, -4.0)]:
        again = stepper(
            {
                "avoider": avoider,
                "pose": {"x": x, "y": y, "yaw": 0.0},
                "goal": {"x": goal[0], "y": goal[1]},
                "scan": empty(),
                "robot": ROBOT,
                "velocity": {"linear": 0.0, "angular": 0.0},
                "options": options,
                "state": state,
            }
        )
        assert again["status"] == "UNREACHABLE"
        assert again["command"]["linear"]["x"] == 0.0 and again["command"]["angular"]["z"] == 0.0
        state = again["state"]


@pytest.mark.parametrize("avoider", BUGS)
def test_a_new_goal_starts_over(engine: Engine, avoider: str) -> None:
    scene = Scene.of(walls=ring_walls(6.0, 0.0, 1.5))
    stepper = engine_stepper(engine)
    run = drive(
        stepper, scene, (0.0, 0.0, 0.0), (6.0, 0.0), avoider=avoider, max_steps=ENCLOSED_STEPS
    )
    assert run.status == "UNREACHABLE"
    x, y, yaw = run.poses[-1]
    elsewhere = step(
        engine,
        avoider=avoider,
        pose={"x": x, "y": y, "yaw": yaw},
        goal={"x": x - 3.0, "y": y},
        scan=scene_scan(scene, x, y, yaw),
        state=run.replies[-1]["state"],
    )
    assert elsewhere.status is StepStatus.RUNNING
    assert memory_of(elsewhere.state)["hits"] == 0


@pytest.mark.parametrize("avoider", BUGS)
def test_running_out_of_boundary_budget_is_no_proof(engine: Engine, avoider: str) -> None:
    run = drive(
        engine_stepper(engine),
        Scene.of(walls=ring_walls(6.0, 0.0, 1.5)),
        (0.0, 0.0, 0.0),
        (6.0, 0.0),
        avoider=avoider,
        options={"max_boundary_m": 3.0},
        max_steps=ENCLOSED_STEPS,
    )
    assert run.status == "LOCAL_MINIMUM"
    assert "max_boundary_m" in run.replies[-1]["message"]


# ------------------------------------------------------------ no fake success


@pytest.mark.parametrize("avoider", BUGS)
def test_goal_reached_is_only_said_within_tolerance(engine: Engine, avoider: str) -> None:
    mid_boundary = step(engine, avoider=avoider, scan=enclosing()).state
    at_goal = step(
        engine,
        avoider=avoider,
        pose={"x": 4.95, "y": 0.0, "yaw": 2.0},
        scan=empty(),
        state=mid_boundary,
    )
    assert at_goal.status is StepStatus.GOAL_REACHED and at_goal.events == ["GOAL_REACHED"]
    assert at_goal.command.linear.x == 0.0
    pushed_off = step(
        engine,
        avoider=avoider,
        pose={"x": 4.7, "y": 0.0, "yaw": 0.0},
        scan=empty(),
        state=at_goal.state,
    )
    assert pushed_off.status is StepStatus.RUNNING  # not "reached" once it is not


def test_bug2_does_not_leave_through_a_wall_at_the_m_line(engine: Engine) -> None:
    """The leave step of common Bug2 code goes toward the goal at the m-line whatever is
    there. Here the robot crosses the m-line closer to the goal than the hit point with
    a wall in the goal direction: it keeps following."""
    hit = step(engine, avoider="bug2", scan=wall_ahead(0.45, 80))  # hit at the origin, d = 5
    memory = memory_of(hit.state)
    assert memory["start"] == [0.0, 0.0]
    before = step(
        engine,
        avoider="bug2",
        pose={"x": 2.0, "y": 0.3, "yaw": -1.5},
        scan=beside_wall(0.5, 1),
        state=hit.state,
    )
    assert before.mode == "BOUNDARY_FOLLOWING"
    wall_to_goal = scene_scan(Scene.of(walls=[[2.4, -3, 2.4, 3]]), 2.0, -0.05, -1.5)
    across = step(
        engine,
        avoider="bug2",
        pose={"x": 2.0, "y": -0.05, "yaw": -1.5},
        scan=wall_to_goal,
        state=before.state,
    )
    assert across.mode == "BOUNDARY_FOLLOWING" and "LEAVE" not in across.events
    free = step(
        engine,
        avoider="bug2",
        pose={"x": 2.0, "y": -0.05, "yaw": -1.5},
        scan=empty(),
        state=before.state,
    )
    assert free.mode == "MOTION_TO_GOAL" and free.events == ["LEAVE"]
