"""The result's shape from the engine: endpoints as requested, the planners'
continuous-waypoint seam, nav_msgs paths, both path encodings, fields and the reply
limit, each checked against values computed here independently."""

from __future__ import annotations

import base64
import json
import math

import numpy as np
import pytest
from reference.support import costmap_spec, open_cost

from wayplan import replies, wire
from wayplan.engine import Engine
from wayplan.errors import ErrorCode, PlanStatus, ReplyTooLarge
from wayplan.grid import LETHAL
from wayplan.models import (
    NavPath,
    PathModel,
    PlanRequest,
    PlanResult,
    planar_quaternion,
    yaw_of,
)
from wayplan.planners.base import PlannerOutput, Termination
from wayplan.settings import WayplanSettings
from wayplan.transports import codec

RES = 0.1
ORIGIN = (-1.0, 2.0, 0.0)


def plan_request(cost: np.ndarray, start, goal, **fields) -> PlanRequest:
    return PlanRequest.model_validate(
        {
            "map": costmap_spec(cost, resolution=RES, origin=ORIGIN),
            "start": start,
            "goal": goal,
            **fields,
        }
    )


def centre(cell) -> tuple[float, float]:
    return ORIGIN[0] + (cell[0] + 0.5) * RES, ORIGIN[1] + (cell[1] + 0.5) * RES


def wire_round_trip(result: PlanResult) -> PlanResult:
    return PlanResult.model_validate_json(codec.encode(result))


def test_first_and_last_pose_are_the_requested_world_points(engine: Engine) -> None:
    start, goal = (-0.93, 2.07, None), (-0.02, 2.81, 0.7)
    result = engine.plan(
        plan_request(
            open_cost(12, 10),
            {"x": start[0], "y": start[1]},
            {"x": goal[0], "y": goal[1], "yaw": goal[2]},
        )
    )
    assert result.status == PlanStatus.SUCCEEDED
    poses = result.path.poses_array
    assert np.allclose(poses[0, :2], start[:2], rtol=0, atol=1e-6)
    assert np.allclose(poses[-1], goal, rtol=0, atol=1e-6)
    # Between them, cell centres; yaw along each segment; length of the poses returned.
    cells = result.path.cells_array
    inner = np.array([centre(c) for c in cells[1:-1]])
    assert np.allclose(poses[1:-1, :2], inner, atol=1e-6)
    steps = np.diff(poses[:, :2], axis=0)
    assert np.allclose(poses[:-1, 2], np.arctan2(steps[:, 1], steps[:, 0]), atol=1e-6)
    assert result.length_m == pytest.approx(np.hypot(*steps.T).sum())


def test_cell_endpoints_are_cell_centres_and_a_moved_goal_is_its_used_cell(
    engine: Engine,
) -> None:
    cost = open_cost(12, 10)
    cost[5, 9] = LETHAL
    result = engine.plan(
        plan_request(cost, {"cell": [1, 1]}, {"x": centre((9, 5))[0], "y": 2.55}, tolerance=0.1)
    )
    assert result.status == PlanStatus.SUCCEEDED and result.goal_cell != (9, 5)
    poses = result.path.poses_array
    assert np.allclose(poses[0, :2], centre((1, 1)), atol=1e-6)
    assert np.allclose(poses[-1, :2], centre(result.goal_cell), atol=1e-6)


def test_start_and_goal_in_one_cell_still_go_from_one_to_the_other(engine: Engine) -> None:
    result = engine.plan(
        plan_request(open_cost(4, 4), {"x": -0.99, "y": 2.01}, {"x": -0.91, "y": 2.09})
    )
    assert result.status == PlanStatus.SUCCEEDED
    assert result.path.cells == [(0, 0), (0, 0)]
    assert np.allclose(result.path.poses_array[:, :2], [(-0.99, 2.01), (-0.91, 2.09)])
    assert result.cost == 0.0 and result.length_m == pytest.approx(math.hypot(0.08, 0.08))


def test_planner_waypoints_become_the_poses_with_their_own_cost_and_length(
    engine: Engine,
) -> None:
    cost = open_cost(12, 10)
    cost[:, 6:] = 126  # step factor 1.5 east of x = 6 (cost_scale 1)
    request = plan_request(cost, {"x": -0.95, "y": 2.05}, {"x": 0.05, "y": 2.55})
    unlimited = Termination.after(60_000, 10**9)
    problem = engine._grid_problem(engine._decode(request.map, None), request, unlimited)
    assert problem.start_xy == (-0.95, 2.05) and problem.goal_xy == (0.05, 2.55)
    waypoints = np.array([[-0.95, 2.05], [-0.45, 2.05], [0.05, 2.55]])
    result = PlanResult(status=PlanStatus.SUCCEEDED, planner="test")
    engine._fill_path(result, problem, PlannerOutput(expanded=3, waypoints=waypoints), request)
    poses = result.path.poses_array
    assert np.allclose(poses[:, :2], waypoints)
    assert np.allclose(poses[:, 2], [0.0, math.pi / 4, math.pi / 4])
    assert result.length_m == pytest.approx(0.5 + math.hypot(0.5, 0.5))
    # 5 cells of length ending in a cost-0 cell, then 5*sqrt(2) ending in a 1.5 one.
    assert result.cost == pytest.approx(5 * 1.0 + 5 * math.sqrt(2) * 1.5)
    assert result.path.cells == [(0, 0), (5, 0), (10, 5)]
    with_yaw = np.column_stack([waypoints, [0.1, 0.2, 0.3]])
    engine._fill_path(result, problem, PlannerOutput(expanded=3, waypoints=with_yaw), request)
    assert np.allclose(result.path.poses_array[:, 2], [0.1, 0.2, 0.3])


def test_json_and_base64_read_back_as_the_same_arrays(engine: Engine) -> None:
    base = plan_request(
        open_cost(30, 20), {"x": -0.95, "y": 2.05}, {"x": 1.83, "y": 3.71, "yaw": -2.0}
    )
    direct = engine.plan(base)
    as_json = wire_round_trip(direct)
    as_b64 = wire_round_trip(engine.plan(base.model_copy(update={"path_encoding": "base64"})))
    assert isinstance(json.loads(codec.encode(direct))["path"]["poses"], list)
    for result in (as_json, as_b64):
        assert np.array_equal(result.path.poses_array, direct.path.poses_array)
        assert np.array_equal(result.path.cells_array, direct.path.cells_array)
        assert result.path.poses == direct.path.poses and result.path.cells == direct.path.cells
    body = json.loads(codec.encode(as_b64))["path"]
    assert body["encoding"] == "base64"
    raw = np.frombuffer(base64.b64decode(body["poses"]), dtype="<f8")
    assert np.array_equal(raw.reshape(-1, 3), direct.path.poses_array)
    cells = np.frombuffer(base64.b64decode(body["cells"]), dtype="<i4")
    assert np.array_equal(cells.reshape(-1, 2), direct.path.cells_array)


@pytest.mark.parametrize("encoding", ["json", "base64"])
def test_model_dump_json_agrees_with_the_wire_encoder(engine: Engine, encoding: str) -> None:
    result = engine.plan(
        plan_request(open_cost(9, 9), {"cell": [0, 0]}, {"cell": [8, 5]}, path_encoding=encoding)
    )
    assert json.loads(result.model_dump_json()) == json.loads(codec.encode(result))


def test_commands_read_back_the_same_from_the_wire_and_fit_the_size_bound(engine: Engine) -> None:
    cost = open_cost(40, 30)
    cost[5:25, 20] = LETHAL
    result = engine.plan(
        plan_request(
            cost, {"cell": [2, 15]}, {"cell": [37, 15]},
            robot={"radius": 0.2}, commands={"rate_hz": 20},
        )
    )  # fmt: skip
    assert result.status == PlanStatus.SUCCEEDED and result.commands is not None
    body = codec.encode(result)
    assert json.loads(result.model_dump_json()) == json.loads(body)
    assert len(body) <= replies.size_bound(result) <= 1.5 * len(body)
    back = wire_round_trip(result).commands
    assert np.array_equal(back.commands_array, result.commands.commands_array)
    assert np.array_equal(back.trajectory_array, result.commands.trajectory_array)
    first = json.loads(body)["commands"]["commands"][1]
    assert set(first) == {"t", "linear", "angular"} and set(first["linear"]) == {"x"}


def test_nav_msgs_path_is_a_ros_message_with_the_request_frame(engine: Engine) -> None:
    request = plan_request(
        open_cost(12, 10),
        {"x": -0.95, "y": 2.05},
        {"x": -0.05, "y": 2.85, "yaw": -1.0},
        path_format="nav_msgs",
        frame_id="odom",
    )
    result = engine.plan(request)
    body = json.loads(codec.encode(result))["path"]
    assert set(body) == {"header", "poses"} and body["header"]["frame_id"] == "odom"
    assert set(body["header"]["stamp"]) == {"sec", "nanosec"}
    plain = engine.plan(request.model_copy(update={"path_format": "wayplan"})).path.poses_array
    assert len(body["poses"]) == len(plain)
    for pose, expected in zip(body["poses"], plain, strict=True):
        position, q = pose["pose"]["position"], pose["pose"]["orientation"]
        assert (position["x"], position["y"], position["z"]) == pytest.approx(
            (expected[0], expected[1], 0.0), abs=1e-6
        )
        assert q["x"] == q["y"] == 0.0
        assert q["z"] ** 2 + q["w"] ** 2 == pytest.approx(1.0, abs=1e-5)
        assert math.atan2(2 * q["w"] * q["z"], 1 - 2 * q["z"] ** 2) == pytest.approx(
            expected[2], abs=1e-5
        )
    back = wire_round_trip(result)
    assert isinstance(back.path, NavPath) and back.path.header.frame_id == "odom"
    assert np.allclose(back.path.poses_array, plain, atol=1e-5)


def test_quaternion_and_yaw_round_trip() -> None:
    yaw = np.linspace(-math.pi + 1e-9, math.pi, 101)
    qz, qw = planar_quaternion(yaw)
    assert np.allclose(yaw_of(qz, qw), yaw)
    assert np.allclose(qz**2 + qw**2, 1.0)


def test_nav_msgs_is_json_only() -> None:
    with pytest.raises(ValueError, match="nav_msgs"):
        plan_request(
            open_cost(2, 2),
            {"cell": [0, 0]},
            {"cell": [1, 1]},
            path_format="nav_msgs",
            path_encoding="base64",
        )


def test_field_is_base64_float32_and_downsampled_on_request(engine: Engine) -> None:
    cost = open_cost(37, 23)
    cost[5:18, 20] = LETHAL
    fields = {"planner": "grassfire", "options": {"return_field": True}}
    full = engine.plan(plan_request(cost, {"cell": [0, 0]}, {"cell": [36, 22]}, **fields))
    body = json.loads(codec.encode(full))["field"]
    assert body["encoding"] == "base64" and isinstance(body["data"], str)
    assert (body["width"], body["height"], body["scale"]) == (37, 23, 1)
    array = full.field.array
    assert array.dtype == np.float32 and array.shape == (23, 37)
    assert array[22, 36] == 0.0 and array[5, 20] == -1.0  # distance from the goal
    small = engine.plan(
        plan_request(cost, {"cell": [0, 0]}, {"cell": [36, 22]}, field_size=[10, 10], **fields)
    )
    assert small.field.scale == 4 and (small.field.width, small.field.height) == (10, 6)
    expected, _ = wire.downsample_field(array.astype(np.float64), (10, 10))
    assert np.allclose(wire_round_trip(small).field.array, expected, rtol=1e-6)


def test_reply_over_the_limit_is_refused_before_encoding() -> None:
    cost = open_cost(200, 200)
    request = plan_request(cost, {"cell": [0, 0]}, {"cell": [199, 199]})
    full = Engine(WayplanSettings(zenoh_enabled=False)).plan(request)
    size = len(codec.encode(full))
    bound = replies.size_bound(full)
    assert size <= bound <= 1.5 * size
    tight = Engine(WayplanSettings(zenoh_enabled=False, max_reply_bytes=size - 1))
    with pytest.raises(ReplyTooLarge) as refused:
        tight.plan(request)
    assert refused.value.code == ErrorCode.REPLY_TOO_LARGE and refused.value.http_status == 422
    assert refused.value.detail("max_reply_bytes") == size - 1
    b64 = Engine(WayplanSettings(zenoh_enabled=False)).plan(
        request.model_copy(update={"path_encoding": "base64"})
    )
    assert len(codec.encode(b64)) <= replies.size_bound(b64) <= len(codec.encode(b64)) + 1024


def test_a_long_path_has_no_per_pose_objects_until_read(engine: Engine) -> None:
    cost = open_cost(300, 300)
    result = engine.plan(plan_request(cost, {"cell": [0, 0]}, {"cell": [299, 0]}))
    assert isinstance(result.path, PathModel) and isinstance(result.path.poses, wire.Rows)
    assert len(result.path.poses) == 300 and result.path.poses[3].x == pytest.approx(
        centre((3, 0))[0]
    )


def test_a_path_sent_back_with_cells_beyond_int32_is_a_clear_422() -> None:
    from wayplan.errors import InvalidRequest
    from wayplan.models import ValidatePathRequest
    from wayplan.transports import codec

    body = {"map": {"kind": "builtin", "name": "demo"}, "path": {"cells": [[2**70, 0]]}}
    with pytest.raises(InvalidRequest) as refused:
        codec.decode(ValidatePathRequest, body)
    assert refused.value.details[0]["loc"][:2] == ["path", "cells"]
