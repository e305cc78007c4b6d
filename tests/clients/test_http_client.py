"""HttpClient and AsyncHttpClient against a real uvicorn server on 127.0.0.1."""

from __future__ import annotations

import asyncio

import pytest
from transports.zenoh_harness import DEMO, DEMO_PLAN, free_port, open_grid

from wayplan.errors import PlanStatus
from wayplan.models import PlanRequest, ValidatePathRequest
from wayplan_client import (
    UNAVAILABLE,
    AsyncHttpClient,
    BuiltinMapInfo,
    HttpClient,
    PlannerInfo,
    PlanResult,
    ValidatePathResult,
    WayplanError,
)


def test_methods_return_typed_results(http_server, reference_engine) -> None:
    expected = reference_engine.plan(PlanRequest.model_validate(DEMO_PLAN))
    with HttpClient(http_server.url) as client:
        by_dict = client.plan(DEMO_PLAN)
        by_model = client.plan(PlanRequest.model_validate(DEMO_PLAN))
        by_keywords = client.plan(**DEMO_PLAN, planner="astar")
        merged = client.plan(DEMO_PLAN, planner="dijkstra")
        for result in (by_dict, by_model, by_keywords):
            assert isinstance(result, PlanResult)
            assert result.status == PlanStatus.SUCCEEDED and result.path == expected.path
            assert result.cost == expected.cost
        assert merged.planner == "dijkstra"
        checked = client.validate_path(map=DEMO, cells=[[5, 5], [0, 0]])
        assert isinstance(checked, ValidatePathResult)
        assert checked == reference_engine.validate_path(
            ValidatePathRequest.model_validate({"map": DEMO, "cells": [[5, 5], [0, 0]]})
        )
        planners = client.planners()
        assert all(isinstance(p, PlannerInfo) for p in planners)
        assert planners == reference_engine.planners()
        maps = client.maps()
        assert all(isinstance(m, BuiltinMapInfo) for m in maps)
        assert "demo" in {m.name for m in maps}


@pytest.mark.parametrize(
    ("body", "code", "status"),
    [
        ({**DEMO_PLAN, "planner": "teleport"}, "INVALID_PLANNER", 404),
        ({**DEMO_PLAN, "map": {"kind": "builtin", "name": "moon"}}, "MAP_NOT_FOUND", 404),
        ({"map": DEMO}, "INVALID_REQUEST", 422),
    ],
)
def test_error_replies_raise_wayplan_error(http_server, body, code: str, status: int) -> None:
    with HttpClient(http_server.url) as client, pytest.raises(WayplanError) as caught:
        client.plan(body)
    assert caught.value.code == code and caught.value.http_status == status
    assert caught.value.message
    if code == "INVALID_REQUEST":
        assert any(d["loc"] for d in caught.value.details)


def test_gzip_compressed_body(http_server) -> None:
    body = {
        "map": open_grid(1000),
        "start": {"cell": [0, 0]},
        "goal": {"cell": [999, 999]},
        "planner": "astar",
    }
    with HttpClient(http_server.url, compress=True) as client:
        assert client.plan(body).status == PlanStatus.SUCCEEDED


def test_unreachable_server_is_unavailable() -> None:
    client = HttpClient(f"http://127.0.0.1:{free_port()}", timeout_s=2.0)
    with client, pytest.raises(WayplanError) as caught:
        client.planners()
    assert caught.value.code == UNAVAILABLE


def test_async_client(http_server, reference_engine) -> None:
    expected = reference_engine.plan(PlanRequest.model_validate(DEMO_PLAN))

    async def run() -> None:
        async with AsyncHttpClient(http_server.url) as client:
            results = await asyncio.gather(*(client.plan(DEMO_PLAN) for _ in range(8)))
            assert all(r.path == expected.path for r in results)
            assert (await client.planners()) == reference_engine.planners()
            checked = await client.validate_path({"map": DEMO, "cells": [[5, 5]]})
            assert checked.valid
            assert {m.name for m in await client.maps()} >= {"demo"}
            with pytest.raises(WayplanError) as caught:
                await client.plan({**DEMO_PLAN, "planner": "teleport"})
            assert caught.value.code == "INVALID_PLANNER"

    asyncio.run(run())
