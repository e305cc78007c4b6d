"""The HTTP API against a live server: every endpoint, map kind, point kind and error code."""

from __future__ import annotations

import gzip
import json
import logging
import re
import time
from typing import Any

import httpx
import numpy as np
import pytest
from openapi_spec_validator import validate

from wayplan.planners import registry

from .conftest import BODY_LIMIT, CELL_LIMIT, MapKit, assert_same_plan, far_free_cells, grid_spec


def plan_body(map_spec: dict[str, Any], start: dict, goal: dict, **extra: Any) -> dict:
    return {"map": map_spec, "start": start, "goal": goal, **extra}


def error_of(reply: httpx.Response, status: int, code: str) -> dict[str, Any]:
    assert reply.status_code == status, reply.text
    assert reply.headers["content-type"] == "application/json"
    body = reply.json()
    assert set(body) == {"error"} and set(body["error"]) == {"code", "message", "details"}
    assert body["error"]["code"] == code, body
    # One shape for every error's details: a list of {"loc", "msg", "type", ...}.
    details = body["error"]["details"]
    assert isinstance(details, list), body
    for item in details:
        assert isinstance(item["loc"], list) and item["msg"] and item["type"], body
    return body["error"]


# ------------------------------------------------------------ endpoints


def test_healthz(client: httpx.Client) -> None:
    reply = client.get("/healthz")
    assert reply.status_code == 200 and reply.json() == {"status": "ok"}


def test_readyz_after_warmup(client: httpx.Client) -> None:
    reply = client.get("/readyz")
    assert reply.status_code == 200
    assert reply.json() == {"ready": True, "kernels": True, "zenoh": "disabled"}


def test_planners_lists_the_registry(client: httpx.Client) -> None:
    reply = client.get("/v1/planners")
    assert reply.status_code == 200
    infos = {info["name"]: info for info in reply.json()}
    assert sorted(infos) == sorted(spec.name for spec in registry.all_planners())
    for spec in registry.all_planners():
        info = infos[spec.name]
        assert info["description"] and set(info["map_kinds"]) == set(spec.map_kinds)
        schema = info["options_schema"]
        assert schema == spec.options.model_json_schema()
        assert all("default" in prop for prop in schema.get("properties", {}).values())


def test_maps_lists_the_builtin_demo(client: httpx.Client) -> None:
    reply = client.get("/v1/maps")
    assert reply.status_code == 200
    demo = {info["name"]: info for info in reply.json()}["demo"]
    assert demo["width"] > 0 and demo["height"] > 0 and demo["resolution"] > 0


def test_openapi_is_valid_and_documents_every_error(client: httpx.Client) -> None:
    doc = client.get("/openapi.json").json()
    validate(doc)
    operations = {
        op["operationId"]: (path, method, op)
        for path, item in doc["paths"].items()
        for method, op in item.items()
    }
    assert set(operations) == {
        "plan",
        "plan_stream",
        "list_planners",
        "validate_path",
        "step",
        "list_avoiders",
        "list_maps",
        "healthz",
        "readyz",
        "version",
        "status",
    }
    for name, model in (
        ("plan", "PlanRequest"),
        ("validate_path", "ValidatePathRequest"),
        ("step", "StepRequest"),
    ):
        _, method, op = operations[name]
        assert method == "post"
        body = op["requestBody"]["content"]["application/json"]["schema"]
        assert body == {"$ref": f"#/components/schemas/{model}"}
        for status in ("404", "413", "415", "422", "500", "503"):
            schema = op["responses"][status]["content"]["application/json"]["schema"]
            assert schema == {"$ref": "#/components/schemas/ErrorReply"}
        assert "Retry-After" in op["responses"]["503"]["headers"]
    assert operations["plan"][2]["responses"]["200"]["content"]["application/json"]["schema"] == {
        "$ref": "#/components/schemas/PlanResult"
    }
    assert {"PlanRequest", "PlanResult", "ErrorReply", "OccupancyGridMap"} <= set(
        doc["components"]["schemas"]
    )


def test_interactive_docs(client: httpx.Client) -> None:
    reply = client.get("/docs")
    assert reply.status_code == 200 and "swagger" in reply.text.lower()


# ------------------------------------------------------------ map kinds


def _maps(kit: MapKit) -> dict[str, dict[str, Any]]:
    return {
        "occupancy_grid_json": kit.occupancy("json"),
        "occupancy_grid_base64": kit.occupancy("base64"),
        "costmap_json": kit.costmap("json"),
        "costmap_base64": kit.costmap("base64"),
        "movingai": kit.movingai(),
        "map_server": kit.map_server(),
        "image": kit.image(),
        "builtin": kit.builtin("demo"),
    }


@pytest.mark.parametrize(
    "name",
    [
        "occupancy_grid_json",
        "occupancy_grid_base64",
        "costmap_json",
        "costmap_base64",
        "movingai",
        "map_server",
        "image",
        "builtin",
    ],
)
def test_plan_on_each_grid_map_kind(
    name: str, client: httpx.Client, map_kit: MapKit, http_settings, direct_plan
) -> None:
    spec = _maps(map_kit)[name]
    start, goal = far_free_cells(spec, http_settings)
    body = plan_body(spec, {"cell": start}, {"cell": goal})
    reply = client.post("/v1/plan", json=body)
    assert reply.status_code == 200, reply.text
    result = reply.json()
    assert result["status"] == "SUCCEEDED", result["message"]
    assert result["path"]["cells"][0] == start and result["path"]["cells"][-1] == goal
    assert len(result["path"]["poses"]) == len(result["path"]["cells"])
    assert result["length_m"] > 0 and result["planning_time_ms"] >= 0
    assert_same_plan(result, direct_plan(body))


def test_plan_on_a_graph_by_node_id(client: httpx.Client, map_kit: MapKit, direct_plan) -> None:
    body = plan_body(map_kit.graph(), {"node": "n00"}, {"node": "n22"}, planner="dijkstra")
    reply = client.post("/v1/plan", json=body)
    assert reply.status_code == 200, reply.text
    result = reply.json()
    assert result["status"] == "SUCCEEDED"
    assert result["path"]["nodes"][0] == "n00" and result["path"]["nodes"][-1] == "n22"
    assert_same_plan(result, direct_plan(body))


def test_plan_on_a_graph_by_position(client: httpx.Client, map_kit: MapKit) -> None:
    """x/y on a graph whose nodes all have positions snaps to the nearest node."""
    by_xy = client.post(
        "/v1/plan", json=plan_body(map_kit.graph(), {"x": 0.1, "y": -0.2}, {"x": 2.2, "y": 1.9})
    ).json()
    by_id = client.post(
        "/v1/plan", json=plan_body(map_kit.graph(), {"node": "n00"}, {"node": "n22"})
    ).json()
    assert by_xy["status"] == "SUCCEEDED" and by_xy["path"] == by_id["path"]


def test_world_and_cell_points_agree(client: httpx.Client) -> None:
    """{"x", "y"} in metres names the cell it falls in; an optional yaw ends the path."""
    origin = {"x": -1.0, "y": 2.0, "yaw": 0.0}
    spec = grid_spec(np.zeros((20, 30), dtype=np.int8), resolution=0.1, origin=origin)
    by_cell = client.post(
        "/v1/plan", json=plan_body(spec, {"cell": [2, 3]}, {"cell": [25, 17]})
    ).json()
    world = plan_body(
        spec, {"x": -1.0 + 0.25, "y": 2.0 + 0.35}, {"x": -1.0 + 2.55, "y": 2.0 + 1.75, "yaw": 1.25}
    )
    by_xy = client.post("/v1/plan", json=world).json()
    assert by_cell["status"] == by_xy["status"] == "SUCCEEDED"
    assert by_xy["path"]["cells"] == by_cell["path"]["cells"]
    assert by_xy["path"]["poses"][-1]["yaw"] == pytest.approx(1.25)
    assert by_xy["start_cell"] == [2, 3] and by_xy["goal_cell"] == [25, 17]


def test_builtin_demo_in_metres(client: httpx.Client) -> None:
    body = plan_body(
        {"kind": "builtin", "name": "demo"},
        {"x": 0.5, "y": 0.5},
        {"x": 9.0, "y": 1.0},
        robot={"radius": 0.1},
    )
    result = client.post("/v1/plan", json=body).json()
    assert result["status"] == "SUCCEEDED", result["message"]


def test_planning_failures_are_200_with_a_status(client: httpx.Client) -> None:
    wall = np.zeros((10, 10), dtype=np.int8)
    wall[:, 5] = 100
    spec = grid_spec(wall)
    cases = {
        "NO_VALID_PATH": ({"cell": [0, 0]}, {"cell": [9, 9]}),
        "START_OCCUPIED": ({"cell": [5, 0]}, {"cell": [9, 9]}),
        "GOAL_OCCUPIED": ({"cell": [0, 0]}, {"cell": [5, 9]}),
        "START_OUTSIDE_MAP": ({"cell": [-1, 0]}, {"cell": [9, 9]}),
        "GOAL_OUTSIDE_MAP": ({"cell": [0, 0]}, {"cell": [10, 9]}),
    }
    for status, (start, goal) in cases.items():
        reply = client.post("/v1/plan", json=plan_body(spec, start, goal))
        assert reply.status_code == 200
        assert reply.json()["status"] == status and reply.json()["message"]
    tight = client.post(
        "/v1/plan",
        json=plan_body(
            grid_spec(np.zeros((200, 200), np.int8)),
            {"cell": [0, 0]},
            {"cell": [199, 199]},
            max_expansions=10,
        ),
    )
    assert tight.status_code == 200 and tight.json()["status"] == "TIMEOUT"


def test_gzip_body(client: httpx.Client, map_kit: MapKit) -> None:
    body = plan_body(
        grid_spec(np.zeros((1000, 1000), np.int8)), {"cell": [0, 0]}, {"cell": [999, 999]}
    )
    raw = json.dumps(body).encode()
    packed = gzip.compress(raw)
    assert len(packed) < len(raw) // 100
    reply = client.post(
        "/v1/plan",
        content=packed,
        headers={"Content-Encoding": "gzip", "Content-Type": "application/json"},
    )
    assert reply.status_code == 200, reply.text
    assert reply.json()["status"] == "SUCCEEDED"


# --------------------------------------------------------- validate-path


def test_validate_path(client: httpx.Client) -> None:
    grid = np.zeros((10, 10), dtype=np.int8)
    grid[4, 4] = 100
    spec = grid_spec(grid, resolution=0.5)
    ok = client.post("/v1/validate-path", json={"map": spec, "cells": [[0, 0], [1, 1], [2, 2]]})
    assert ok.status_code == 200 and ok.json() == {"valid": True, "invalid_indices": []}
    bad = client.post(
        "/v1/validate-path", json={"map": spec, "cells": [[3, 3], [4, 4], [5, 5], [10, 0]]}
    )
    assert bad.json() == {"valid": False, "invalid_indices": [1, 3]}
    poses = [{"x": 0.25, "y": 0.25}, {"x": 2.25, "y": 2.25, "yaw": 0.5}]
    by_pose = client.post("/v1/validate-path", json={"map": spec, "poses": poses})
    assert by_pose.json() == {"valid": False, "invalid_indices": [1]}
    inflated = client.post(
        "/v1/validate-path", json={"map": spec, "cells": [[3, 4]], "robot": {"radius": 0.6}}
    )
    assert inflated.json()["valid"] is False


def test_validate_path_of_a_planned_path(client: httpx.Client, map_kit: MapKit) -> None:
    spec = map_kit.occupancy("base64")
    plan = client.post(
        "/v1/plan", json=plan_body(spec, {"cell": [0, 0]}, {"cell": [63, 63]})
    ).json()
    assert plan["status"] == "SUCCEEDED"
    check = client.post("/v1/validate-path", json={"map": spec, "poses": plan["path"]["poses"]})
    assert check.json() == {"valid": True, "invalid_indices": []}


# --------------------------------------------------------------- errors


def test_malformed_json_is_422(client: httpx.Client) -> None:
    for raw in (b"{not json", b"", b"[1, 2]", '{"map": "\xff"}'.encode("latin-1")):
        error = error_of(
            client.post("/v1/plan", content=raw, headers={"Content-Type": "application/json"}),
            422,
            "INVALID_REQUEST",
        )
        assert error["message"]


def test_wrong_field_is_422_pointing_at_the_field(client: httpx.Client) -> None:
    body = plan_body(
        {"kind": "builtin", "name": "demo"}, {"x": "east", "y": 0.5}, {"x": 1.0, "y": 1.0}
    )
    error = error_of(client.post("/v1/plan", json=body), 422, "INVALID_REQUEST")
    assert any(
        d["loc"][:2] == ["start", "WorldPoint"] and d["loc"][-1] == "x" for d in error["details"]
    ), error
    unknown = error_of(
        client.post("/v1/plan", json={**body, "start": {"x": 0.5, "y": 0.5}, "plannr": "astar"}),
        422,
        "INVALID_REQUEST",
    )
    assert unknown["details"] == [
        {"loc": ["plannr"], "msg": "Extra inputs are not permitted", "type": "extra_forbidden"}
    ]
    options = error_of(
        client.post(
            "/v1/plan", json={**body, "start": {"x": 0.5, "y": 0.5}, "options": {"connectivity": 6}}
        ),
        422,
        "INVALID_REQUEST",
    )
    assert options["details"][0]["loc"][:2] == ["options", "connectivity"]


def test_request_the_engine_rejects_is_422(
    client: httpx.Client, map_kit: MapKit, http_settings
) -> None:
    demo = {"kind": "builtin", "name": "demo"}
    too_long = plan_body(
        demo, {"x": 0.5, "y": 0.5}, {"x": 1, "y": 1}, deadline_ms=http_settings.max_deadline_ms * 2
    )
    (deadline,) = error_of(client.post("/v1/plan", json=too_long), 422, "INVALID_REQUEST")[
        "details"
    ]
    assert deadline["loc"] == ["deadline_ms"] and deadline["max"] == http_settings.max_deadline_ms
    graph_on_grid_planner = plan_body(
        map_kit.graph(), {"node": "n00"}, {"node": "n22"}, planner="grassfire"
    )
    error_of(client.post("/v1/plan", json=graph_on_grid_planner), 422, "INVALID_REQUEST")
    bad_map = plan_body(
        {**grid_spec(np.zeros((4, 4), np.int8)), "data": [0, 0, 0]},
        {"cell": [0, 0]},
        {"cell": [1, 1]},
    )
    error_of(client.post("/v1/plan", json=bad_map), 422, "INVALID_MAP")
    both = {"map": demo, "cells": [[1, 1]], "poses": [{"x": 0, "y": 0}]}
    error_of(client.post("/v1/validate-path", json=both), 422, "INVALID_REQUEST")


def test_unknown_planner_is_404_listing_the_valid_ones(client: httpx.Client) -> None:
    body = plan_body(
        {"kind": "builtin", "name": "demo"},
        {"x": 0.5, "y": 0.5},
        {"x": 1, "y": 1},
        planner="rrt_star",
    )
    error = error_of(client.post("/v1/plan", json=body), 404, "INVALID_PLANNER")
    for spec in registry.all_planners():
        assert spec.name in error["message"]


def test_unknown_builtin_map_is_404(client: httpx.Client) -> None:
    body = plan_body({"kind": "builtin", "name": "atlantis"}, {"x": 0, "y": 0}, {"x": 1, "y": 1})
    error = error_of(client.post("/v1/plan", json=body), 404, "MAP_NOT_FOUND")
    assert "demo" in error["message"]
    error_of(
        client.post("/v1/validate-path", json={"map": body["map"], "cells": [[0, 0]]}),
        404,
        "MAP_NOT_FOUND",
    )


def test_body_over_the_limit_is_413(client: httpx.Client) -> None:
    blob = b" " * (BODY_LIMIT + 1)
    error_of(client.post("/v1/plan", content=blob), 413, "PAYLOAD_TOO_LARGE")

    def chunks():  # no Content-Length: the limit is enforced on the stream itself
        for _ in range(BODY_LIMIT // 65536 + 2):
            yield b" " * 65536

    error_of(client.post("/v1/plan", content=chunks()), 413, "PAYLOAD_TOO_LARGE")


def test_gzip_bomb_is_413_and_stops_at_the_limit(client: httpx.Client) -> None:
    bomb = gzip.compress(b"\0" * (64 * 1024 * 1024), compresslevel=9)  # 64 MiB in ~64 KiB
    assert len(bomb) < BODY_LIMIT // 16
    started = time.perf_counter()
    reply = client.post("/v1/plan", content=bomb, headers={"Content-Encoding": "gzip"})
    error = error_of(reply, 413, "PAYLOAD_TOO_LARGE")
    assert "decompressed" in error["message"]
    assert time.perf_counter() - started < 5.0


def test_bad_encodings(client: httpx.Client) -> None:
    error_of(
        client.post("/v1/plan", content=b"{}", headers={"Content-Encoding": "gzip"}),
        422,
        "INVALID_REQUEST",
    )
    truncated = gzip.compress(b'{"map": {}}')[:-6]
    error_of(
        client.post("/v1/plan", content=truncated, headers={"Content-Encoding": "gzip"}),
        422,
        "INVALID_REQUEST",
    )
    error_of(
        client.post("/v1/plan", content=b"{}", headers={"Content-Encoding": "br"}),
        415,
        "INVALID_REQUEST",
    )


def test_map_over_the_cell_limit_is_413(client: httpx.Client) -> None:
    side = int(CELL_LIMIT**0.5) + 1
    spec = {"kind": "occupancy_grid", "width": side, "height": side, "data": ""}
    body = plan_body({**spec, "encoding": "base64"}, {"cell": [0, 0]}, {"cell": [1, 1]})
    error = error_of(client.post("/v1/plan", json=body), 413, "MAP_TOO_LARGE")
    assert error["details"][0]["max_cells"] == CELL_LIMIT
    error_of(
        client.post("/v1/validate-path", json={"map": body["map"], "cells": [[0, 0]]}),
        413,
        "MAP_TOO_LARGE",
    )


def test_unknown_route_and_method_use_the_error_shape(client: httpx.Client) -> None:
    error_of(client.get("/v1/nowhere"), 404, "INVALID_REQUEST")
    reply = client.get("/v1/plan")
    error_of(reply, 405, "INVALID_REQUEST")
    assert reply.headers["allow"] == "POST"


# ----------------------------------------------------------- request id


def test_request_id_round_trip(client: httpx.Client) -> None:
    body = plan_body(
        {"kind": "builtin", "name": "demo"}, {"x": 0.5, "y": 0.5}, {"x": 1.0, "y": 1.0}
    )
    mine = client.post("/v1/plan", json=body, headers={"X-Request-ID": "robot-7/42"})
    assert mine.headers["x-request-id"] == "robot-7/42"
    assert mine.json()["request_id"] == "robot-7/42"
    in_body = client.post(
        "/v1/plan", json={**body, "request_id": "from-body"}, headers={"X-Request-ID": "robot-7/43"}
    )
    assert in_body.json()["request_id"] == "from-body"
    assert in_body.headers["x-request-id"] == "robot-7/43"
    fresh = client.get("/healthz").headers["x-request-id"]
    assert re.fullmatch(r"[0-9a-f]{32}", fresh)
    for junk in ("has space", "x" * 129):
        replaced = client.get("/healthz", headers={"X-Request-ID": junk})
        assert re.fullmatch(r"[0-9a-f]{32}", replaced.headers["x-request-id"])
    error = client.post("/v1/plan", content=b"{", headers={"X-Request-ID": "bad-1"})
    assert error.status_code == 422 and error.headers["x-request-id"] == "bad-1"
    too_big = client.post(
        "/v1/plan", content=b" " * (BODY_LIMIT + 1), headers={"X-Request-ID": "big-1"}
    )
    assert too_big.status_code == 413 and too_big.headers["x-request-id"] == "big-1"


def _logged_fields(client: httpx.Client, caplog: pytest.LogCaptureFixture, body: dict, rid: str):
    """The one JSON log line of one plan request (waits for it: it is written after the
    reply is sent)."""
    with caplog.at_level(logging.INFO, logger="wayplan.http"):
        client.post("/v1/plan", json=body, headers={"X-Request-ID": rid})
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            lines = [
                r
                for r in caplog.records
                if getattr(r, "wayplan_fields", {}).get("request_id") == rid
            ]
            if lines:
                break
            time.sleep(0.01)
    assert len(lines) == 1
    fields = json.loads(lines[0].getMessage())
    assert fields == lines[0].wayplan_fields
    return fields


def test_one_structured_log_line_per_request(
    client: httpx.Client, caplog: pytest.LogCaptureFixture
) -> None:
    body = plan_body(
        grid_spec(np.zeros((30, 40), np.int8)),
        {"cell": [0, 0]},
        {"cell": [39, 29]},
        planner="dijkstra",
    )
    fields = _logged_fields(client, caplog, body, "log-me")
    assert fields["method"] == "POST" and fields["path"] == "/v1/plan"
    assert fields["planner"] == "dijkstra" and fields["map_cells"] == 1200
    assert fields["status"] == "SUCCEEDED" and fields["http_status"] == 200
    assert fields["planning_time_ms"] >= 0 and fields["total_ms"] >= fields["planning_time_ms"]


def test_the_log_line_has_the_decoded_map_size_of_a_builtin_map(
    client: httpx.Client, caplog: pytest.LogCaptureFixture
) -> None:
    """A builtin (or Moving AI, map_server, image) map's size is known only once decoded."""
    body = plan_body({"kind": "builtin", "name": "demo"}, {"cell": [2, 2]}, {"cell": [5, 5]})
    fields = _logged_fields(client, caplog, body, "log-builtin")
    assert fields["map_kind"] == "builtin" and fields["map_cells"] == 200 * 120
    assert 0 <= fields["decode_ms"] <= fields["total_ms"]
