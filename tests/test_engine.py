"""The engine end to end: request model in, result model out.

Goal tolerance, robot-radius inflation, unknown space, cell costs, frames (origin and
yaw), option validation, the catalogue, determinism, and plans on the Nav2 maps in
the shared data (tb3_sandbox, warehouse) with poses checked in the map frame.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from reference import naive
from reference.support import Nav2Map, costmap_spec, open_cost, read_pgm

from wayplan.errors import InvalidPlanner, InvalidRequest, PlanStatus
from wayplan.grid import LETHAL
from wayplan.models import PlanRequest, PlanResult, wire_models
from wayplan.planners import registry

PLANNERS = [spec.name for spec in registry.all_planners()]
GRID_PLANNERS = [spec.name for spec in registry.all_planners() if "grid" in spec.map_kinds]
# Planners that promise a path whenever one exists (a potential field may stop in a
# local minimum instead): the tests that expect SUCCEEDED or NO_VALID_PATH run these.
COMPLETE_GRID_PLANNERS = [
    spec.name
    for spec in registry.all_planners()
    if "grid" in spec.map_kinds and spec.capabilities.complete
]


def request(
    cost: np.ndarray, start, goal, *, resolution: float = 1.0, origin=(0.0, 0.0, 0.0), **fields
) -> PlanRequest:
    def point(p):
        return p if isinstance(p, dict) else {"cell": list(p)}

    return PlanRequest.model_validate(
        {
            "map": costmap_spec(cost, resolution=resolution, origin=origin),
            "start": point(start),
            "goal": point(goal),
            **fields,
        }
    )


def cells_of(result: PlanResult) -> list[tuple[int, int]]:
    return [tuple(c) for c in result.path.cells]


# ------------------------------------------------------------------- tolerance


def tolerance_map() -> np.ndarray:
    """Goal (6, 6) inside a lethal block; the only free cell 2 cells away is (8, 6)."""
    cost = open_cost(12, 12)
    cost[5:8, 5:8] = LETHAL
    cost[4, 6] = cost[6, 4] = cost[8, 6] = LETHAL
    return cost


@pytest.mark.parametrize("planner", COMPLETE_GRID_PLANNERS)
def test_blocked_goal_with_tolerance_uses_the_nearest_free_cell(engine, planner: str) -> None:
    result = engine.plan(
        request(tolerance_map(), (0, 0), (6, 6), resolution=0.5, planner=planner, tolerance=1.0)
    )  # 1 m = 2 cells
    assert result.status == PlanStatus.SUCCEEDED, result.message
    assert result.goal_cell == (8, 6)
    assert cells_of(result)[-1] == (8, 6)
    assert result.start_cell == (0, 0)


@pytest.mark.parametrize("tolerance", [0.0, 0.9])
@pytest.mark.parametrize("planner", GRID_PLANNERS)
def test_blocked_goal_without_enough_tolerance_is_occupied(
    engine, planner: str, tolerance: float
) -> None:
    result = engine.plan(
        request(
            tolerance_map(), (0, 0), (6, 6), resolution=0.5, planner=planner, tolerance=tolerance
        )
    )
    assert result.status == PlanStatus.GOAL_OCCUPIED
    assert "tolerance" in result.message


def test_tolerance_picks_the_nearest_cell_not_the_first_one_found(engine) -> None:
    """Goal (5, 5) in a 5 x 5 lethal block. Within 3.2 cells the only free cells are (8, 5),
    3 away, and (4, 2), (6, 2), (2, 4), ... at sqrt(10): (4, 2) comes first row by row but
    (8, 5) is nearer."""
    cost = open_cost(11, 11)
    cost[3:8, 3:8] = LETHAL
    cost[2, 5] = cost[5, 2] = cost[8, 5] = LETHAL  # cells (5, 2), (2, 5), (5, 8)
    result = engine.plan(request(cost, (0, 0), (5, 5), tolerance=3.2))
    assert result.status == PlanStatus.SUCCEEDED
    assert result.goal_cell == (8, 5)
    assert cells_of(result)[-1] == (8, 5)


def test_tolerance_ties_break_by_row_then_column(engine) -> None:
    cost = open_cost(9, 9)
    cost[3:6, 3:6] = LETHAL  # goal (4, 4): (4, 2), (2, 4), (6, 4), (4, 6) all 2 away
    result = engine.plan(request(cost, (0, 8), (4, 4), tolerance=2.0))
    assert result.goal_cell == (4, 2)


def test_tolerance_is_ignored_when_the_goal_is_free(engine) -> None:
    result = engine.plan(request(open_cost(8, 8), (0, 0), (5, 5), tolerance=3.0))
    assert result.goal_cell == (5, 5) and cells_of(result)[-1] == (5, 5)


# ------------------------------------------------------------------- inflation


def corridor_map() -> np.ndarray:
    """A wall across the map (row 5) with a gap three cells wide at x = 14..16."""
    cost = open_cost(31, 11)
    cost[5, :] = LETHAL
    cost[5, 14:17] = 0
    return cost


@pytest.mark.parametrize("planner", COMPLETE_GRID_PLANNERS)
@pytest.mark.parametrize(
    ("radius", "passes", "crossing"),
    [(0.0, True, {14, 15, 16}), (0.1, True, {15}), (0.15, True, {15}), (0.2, False, None)],
)
def test_robot_radius_closes_a_narrow_corridor(
    engine, planner: str, radius: float, passes: bool, crossing
) -> None:
    result = engine.plan(
        request(
            corridor_map(),
            (15, 1),
            (15, 9),
            resolution=0.1,
            planner=planner,
            robot={"radius": radius},
        )
    )
    if not passes:
        assert result.status == PlanStatus.NO_VALID_PATH, result.message
        return
    assert result.status == PlanStatus.SUCCEEDED, result.message
    through = {x for x, y in cells_of(result) if y == 5}
    assert through and through <= crossing
    # Every cell of the path keeps the radius from every wall cell (centre to centre).
    walls = np.argwhere(corridor_map() == LETHAL)[:, ::-1]
    for cell in cells_of(result):
        nearest = np.min(np.hypot(*(walls - np.array(cell)).T)) * 0.1
        assert nearest > radius + 1e-9 or radius == 0.0


def test_inflation_leaves_the_request_map_alone(engine) -> None:
    """Inflating for one request must not leak into the next (no shared state)."""
    wide = engine.plan(
        request(corridor_map(), (15, 1), (15, 9), resolution=0.1, robot={"radius": 0.2})
    )
    assert wide.status == PlanStatus.NO_VALID_PATH
    again = engine.plan(request(corridor_map(), (15, 1), (15, 9), resolution=0.1))
    assert again.status == PlanStatus.SUCCEEDED


# ------------------------------------------------------------------- unknown space


def occupancy_request(data: np.ndarray, start, goal, **fields) -> PlanRequest:
    return PlanRequest.model_validate(
        {
            "map": {
                "kind": "occupancy_grid",
                "width": int(data.shape[1]),
                "height": int(data.shape[0]),
                "resolution": 1.0,
                "data": data.ravel().tolist(),
            },
            "start": {"cell": list(start)},
            "goal": {"cell": list(goal)},
            **fields,
        }
    )


@pytest.mark.parametrize("planner", GRID_PLANNERS)
def test_allow_unknown(engine, planner: str) -> None:
    data = np.zeros((9, 7), dtype=int)
    data[4, :] = -1  # an unmapped band across the map
    blocked = engine.plan(occupancy_request(data, (3, 0), (3, 8), planner=planner))
    assert blocked.status == PlanStatus.NO_VALID_PATH
    allowed = engine.plan(
        occupancy_request(data, (3, 0), (3, 8), planner=planner, allow_unknown=True)
    )
    assert allowed.status == PlanStatus.SUCCEEDED
    assert any(y == 4 for _, y in cells_of(allowed))
    if planner != "dfs":
        assert allowed.cost == pytest.approx(8.0)  # unknown costs like free space
    start_unknown = engine.plan(occupancy_request(data, (3, 4), (3, 8), planner=planner))
    assert start_unknown.status == PlanStatus.START_OCCUPIED
    assert "unknown" in start_unknown.message


# ------------------------------------------------------------------- cell costs


def test_cost_scale_steers_around_costly_cells(engine) -> None:
    cost = open_cost(21, 9)
    cost[1:8, 10] = 200  # a costly strip; the rows 0 and 8 round it are free
    straight = engine.plan(request(cost, (2, 4), (18, 4), cost_scale=0.0, planner="dijkstra"))
    assert straight.cost == pytest.approx(16.0)
    assert {y for x, y in cells_of(straight) if x == 10} <= set(range(1, 8))
    around = engine.plan(request(cost, (2, 4), (18, 4), cost_scale=5.0, planner="dijkstra"))
    assert {y for x, y in cells_of(around) if x == 10} <= {0, 8}
    recomputed = naive.path_cost(cells_of(around), cost, 5.0)
    assert around.cost == pytest.approx(recomputed, rel=1e-9)
    assert around.cost < 16.0 * (1 + 5.0 * 200 / 252)


@pytest.mark.parametrize("planner", ["grassfire", "dfs"])
def test_cost_of_non_cost_planners_follows_the_cost_model(engine, planner: str) -> None:
    rng = np.random.default_rng(7)
    cost = rng.integers(0, 253, size=(15, 15)).astype(np.uint8)
    cost[rng.random((15, 15)) < 0.1] = LETHAL
    cost[0, 0] = cost[14, 14] = 0
    optimal = naive.dijkstra(cost <= 252, cost, (0, 0), (14, 14), cost_scale=2.0)
    assert optimal is not None  # the seed was chosen to have a path
    result = engine.plan(request(cost, (0, 0), (14, 14), planner=planner, cost_scale=2.0))
    assert result.status == PlanStatus.SUCCEEDED
    assert result.cost == pytest.approx(naive.path_cost(cells_of(result), cost, 2.0), rel=1e-9)
    assert result.cost >= optimal - 1e-9


# ------------------------------------------------------------------- frames


def test_world_points_and_poses_use_origin_and_yaw(engine) -> None:
    """Origin (1, 2) rotated a quarter turn, 0.5 m cells: cell (3, 1)'s centre is
    local (1.75, 0.75), i.e. world (1 - 0.75, 2 + 1.75)."""
    cost = open_cost(8, 6)
    result = engine.plan(
        request(
            cost,
            {"x": 0.25, "y": 3.75},
            (3, 5),
            resolution=0.5,
            origin=(1.0, 2.0, math.pi / 2),
            planner="astar",
        )
    )
    assert result.status == PlanStatus.SUCCEEDED
    assert result.start_cell == (3, 1)
    cells = cells_of(result)
    assert cells == [(3, y) for y in range(1, 6)]
    for (x, y), pose in zip(cells, result.path.poses, strict=True):
        lx, ly = (x + 0.5) * 0.5, (y + 0.5) * 0.5
        assert (pose.x, pose.y) == pytest.approx((1.0 - ly, 2.0 + lx))
    # Moving up the map's y axis is moving along world -x: yaw pi.
    assert [abs(p.yaw) for p in result.path.poses] == pytest.approx([math.pi] * 5)
    assert result.length_m == pytest.approx(4 * 0.5)


def test_goal_yaw_is_the_last_pose_yaw(engine) -> None:
    result = engine.plan(request(open_cost(6, 6), (0, 0), {"x": 4.5, "y": 0.5, "yaw": 1.25}))
    assert result.path.poses[-1].yaw == pytest.approx(1.25)
    assert result.path.poses[0].yaw == pytest.approx(0.0)


def test_grassfire_field_through_the_engine(engine) -> None:
    cost = open_cost(6, 4)
    cost[:, 3] = LETHAL
    cost[0, 3] = 0  # one opening at the bottom
    cost[3, 5] = LETHAL
    result = engine.plan(
        request(
            cost,
            (0, 3),
            (5, 0),
            planner="grassfire",
            options={"return_field": True, "connectivity": 4},
        )
    )
    assert result.status == PlanStatus.SUCCEEDED
    field = result.field.array
    hops = naive.bfs_hops(cost <= 252, (5, 0), connectivity=4)
    for y in range(4):
        for x in range(6):
            assert field[y, x] == hops.get((x, y), -1), (x, y)
    assert len(result.path.cells) - 1 == hops[(0, 3)]


# ------------------------------------------------------------------- validation


def test_manhattan_with_eight_connectivity_is_rejected(engine) -> None:
    bad = request(
        open_cost(5, 5),
        (0, 0),
        (4, 4),
        planner="astar",
        options={"heuristic": "manhattan", "connectivity": 8},
    )
    with pytest.raises(InvalidRequest) as caught:
        engine.plan(bad)
    assert caught.value.code == "INVALID_REQUEST"
    assert "manhattan" in str(caught.value.details) or "manhattan" in caught.value.message
    ok = engine.plan(
        bad.model_copy(update={"options": {"heuristic": "manhattan", "connectivity": 4}})
    )
    assert ok.status == PlanStatus.SUCCEEDED and ok.cost == pytest.approx(8.0)


@pytest.mark.parametrize(
    "options",
    [
        {"epsilon": 0.5},
        {"epsilon": "fast"},
        {"heuristic": "taxicab"},
        {"connectivity": 6},
        {"diagonal": "sometimes"},
        {"no_such_option": 1},
    ],
)
def test_bad_options_are_invalid_requests(engine, options: dict) -> None:
    with pytest.raises(InvalidRequest) as caught:
        engine.plan(request(open_cost(5, 5), (0, 0), (4, 4), planner="astar", options=options))
    assert caught.value.details and caught.value.details[0]["loc"][0] == "options"


def test_unknown_planner_names_the_valid_ones(engine) -> None:
    with pytest.raises(InvalidPlanner) as caught:
        engine.plan(request(open_cost(5, 5), (0, 0), (4, 4), planner="rrt_star"))
    assert caught.value.code == "INVALID_PLANNER"
    assert caught.value.detail("valid") == sorted(PLANNERS)
    for name in PLANNERS:
        assert name in caught.value.message


def test_deadline_above_the_limit_is_rejected(engine, wayplan_settings) -> None:
    with pytest.raises(InvalidRequest, match="deadline_ms"):
        engine.plan(
            request(
                open_cost(5, 5), (0, 0), (4, 4), deadline_ms=wayplan_settings.max_deadline_ms * 2
            )
        )


def test_catalogue_lists_every_planner(engine) -> None:
    infos = {info.name: info for info in engine.planners()}
    assert set(infos) == set(PLANNERS) >= {"astar", "dijkstra", "grassfire", "dfs"}
    assert infos["astar"].map_kinds == ["graph", "grid"]
    assert infos["dfs"].map_kinds == ["grid"] and infos["grassfire"].map_kinds == ["grid"]
    assert "not an optimal" in infos["dfs"].description
    props = infos["astar"].options_schema["properties"]
    assert props["epsilon"]["default"] == 1.0 and props["epsilon"]["minimum"] == 1.0
    assert {"heuristic", "connectivity", "diagonal"} <= set(props)
    assert props["connectivity"]["default"] == 8
    assert "return_field" in infos["grassfire"].options_schema["properties"]


# ------------------------------------------------------------------- determinism


@pytest.mark.parametrize("planner", GRID_PLANNERS)
def test_the_same_request_twice_gives_the_same_result(engine, planner: str) -> None:
    req = PlanRequest.model_validate(
        {
            "map": {"kind": "builtin", "name": "demo"},
            "start": {"x": 0.5, "y": 0.5},
            "goal": {"x": 9.0, "y": 4.0},
            "planner": planner,
            "request_id": "same-twice",
        }
    )
    first, second = engine.plan(req), engine.plan(req)
    assert first.status == PlanStatus.SUCCEEDED, first.message
    assert first.request_id == "same-twice"
    assert first.model_dump(exclude={"planning_time_ms"}) == second.model_dump(
        exclude={"planning_time_ms"}
    )
    assert first.planning_time_ms > 0


# ------------------------------------------------------------------- Nav2 maps


@pytest.fixture(
    scope="module",
    params=["tb3_sandbox", pytest.param("warehouse", marks=pytest.mark.slow)],  # 1.7 Mcells
)
def nav2_map(request, rosmaps_dir: Path) -> Nav2Map:
    return Nav2Map(rosmaps_dir / f"{request.param}.yaml")


@pytest.mark.parametrize("planner", ["astar", "dijkstra"])
def test_plan_between_two_world_points_on_a_nav2_map(
    engine, nav2_map: Nav2Map, planner: str
) -> None:
    start_cell, goal_cell = nav2_map.far_apart_free_cells()
    start, goal = nav2_map.world(start_cell), nav2_map.world(goal_cell)
    # A point off the cell centre still falls in the same cell.
    start = (start[0] + 0.2 * nav2_map.resolution, start[1] - 0.3 * nav2_map.resolution)
    result = engine.plan(
        PlanRequest.model_validate(
            {
                "map": nav2_map.spec(),
                "start": {"x": start[0], "y": start[1]},
                "goal": {"x": goal[0], "y": goal[1]},
                "planner": planner,
            }
        )
    )
    assert result.status == PlanStatus.SUCCEEDED, result.message
    assert result.start_cell == start_cell and result.goal_cell == goal_cell
    res = nav2_map.resolution
    poses = np.array([(p.x, p.y) for p in result.path.poses])
    cells = np.array(result.path.cells)
    # The path is legal on the independently read map.
    assert not naive.path_problems(cells.tolist(), nav2_map.free, start_cell, goal_cell)
    # Poses are in the map frame: the first is the start point as given (within half a
    # cell of its cell's centre), the last the goal, every other one its cell's centre,
    # all inside the map's bounds.
    expected = np.array(nav2_map.origin[:2]) + (cells + 0.5) * res
    # (Poses are on the 1 µm grid the JSON writer uses.)
    assert np.allclose(poses[0], start, rtol=0, atol=1e-6)
    assert np.allclose(poses[-1], goal, rtol=0, atol=1e-6)
    assert np.all(np.abs(poses[0] - expected[0]) <= res / 2 + 1e-9)
    assert np.allclose(poses[1:], expected[1:], atol=1e-9)
    lo = np.array(nav2_map.origin[:2])
    hi = lo + np.array([nav2_map.width, nav2_map.height]) * res
    assert np.all(poses >= lo) and np.all(poses <= hi)
    # Consecutive poses are one cell apart (orthogonal or diagonal) after the step from
    # the start point, yaw along the path.
    steps = np.hypot(*np.diff(poses, axis=0).T)
    assert np.all(np.isclose(steps[1:], res) | np.isclose(steps[1:], res * math.sqrt(2)))
    yaws = np.array([p.yaw for p in result.path.poses])
    headings = np.arctan2(*np.diff(poses, axis=0)[:, ::-1].T)
    assert np.allclose(yaws[:-1], headings)
    assert yaws[-1] == pytest.approx(headings[-1])
    assert result.length_m == pytest.approx(steps.sum())
    assert result.cost == pytest.approx(
        naive.path_cost(cells.tolist(), np.where(nav2_map.free, 0, LETHAL)), rel=1e-9
    )


def test_nav2_unknown_space_is_blocked_unless_allowed(engine, rosmaps_dir: Path) -> None:
    tb3 = Nav2Map(rosmaps_dir / "tb3_sandbox.yaml")
    pixels = read_pgm(rosmaps_dir / "tb3_sandbox.pgm")[::-1]
    # Grey 205: p = 50/255 = 0.19608, just above free_thresh 0.196, so unknown (trinary).
    unknown = np.argwhere(pixels == 205)[0][::-1]
    cell = (int(unknown[0]), int(unknown[1]))
    assert not tb3.free[cell[1], cell[0]]
    x, y = tb3.world(cell)
    base = {"map": tb3.spec(), "start": {"x": x, "y": y}, "goal": {"x": x, "y": y}}
    assert engine.plan(PlanRequest.model_validate(base)).status == PlanStatus.START_OCCUPIED
    allowed = engine.plan(PlanRequest.model_validate({**base, "allow_unknown": True}))
    assert allowed.status == PlanStatus.SUCCEEDED and allowed.path.cells == [cell]


def test_warmup_runs_every_planner_and_builds_every_wire_model(engine) -> None:
    engine.warmup()  # compiles (or loads) every kernel; must not raise
    # Built on first use elsewhere (defer_build): a service's requests must not pay for it.
    assert [m.__name__ for m in wire_models() if not m.__pydantic_complete__] == []


def test_node_point_on_a_grid_is_rejected(engine) -> None:
    with pytest.raises(InvalidRequest, match="grid"):
        engine.plan(
            PlanRequest.model_validate(
                {
                    "map": costmap_spec(open_cost(4, 4)),
                    "start": {"node": 1},
                    "goal": {"cell": [3, 3]},
                }
            )
        )
