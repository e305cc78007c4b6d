"""HttpClient.plan_events and AsyncHttpClient.plan_events against a real server: typed
events, the service's errors raised, and an iterator closed early ending the stream
on the service (checked through GET /v1/status)."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import httpx
import numpy as np
import pytest

from wayplan.errors import PlanStatus
from wayplan.server import BackgroundServer
from wayplan_client import (
    Accepted,
    AsyncHttpClient,
    HttpClient,
    PlanResult,
    StreamDone,
    TimedTwist,
    WayplanError,
)

ROOM = {
    "kind": "occupancy_grid",
    "width": 80,
    "height": 60,
    "resolution": 0.05,
    "data": [0] * (80 * 60),
}


def room_plan(**extra: Any) -> dict[str, Any]:
    return {
        "map": ROOM,
        "start": {"x": 0.5, "y": 0.5},
        "goal": {"x": 3.5, "y": 2.5},
        "robot": {"radius": 0.1},
        "commands": {"rate_hz": 20, "max_linear_speed": 1.0},
        **extra,
    }


def open_streams(http: httpx.Client) -> int:
    return http.get("/v1/status").json()["streams_open"]


def none_open_within(http: httpx.Client, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while open_streams(http):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def test_both_clients_yield_typed_events(http_server: BackgroundServer) -> None:
    with HttpClient(http_server.url) as client:
        plain = client.plan(room_plan())
        items = list(client.plan_events(room_plan()))

    async def collect() -> list[Any]:
        async with AsyncHttpClient(http_server.url) as async_client:
            return [item async for item in async_client.plan_events(room_plan())]

    assert plain.status is PlanStatus.SUCCEEDED and plain.commands is not None
    for stream in (items, asyncio.run(collect())):
        assert isinstance(stream[0], Accepted) and isinstance(stream[-1], StreamDone)
        (path,) = [item for item in stream if isinstance(item, PlanResult)]
        assert path.status is PlanStatus.SUCCEEDED and path.path == plain.path
        assert path.commands is not None and len(path.commands.commands) == 0
        commands = [item for item in stream if isinstance(item, TimedTwist)]
        rows = np.array([(c.t, c.linear.x, c.angular.z) for c in commands])
        assert np.array_equal(rows, plain.commands.commands_array)
        assert stream[-1].status == "SUCCEEDED" and stream[-1].commands_sent == len(commands)


def test_the_clients_raise_the_services_errors(http_server: BackgroundServer) -> None:
    with HttpClient(http_server.url) as client:
        with pytest.raises(WayplanError) as before:  # refused before the stream starts
            list(client.plan_events(room_plan(planner="teleport")))
        assert (before.value.code, before.value.http_status) == ("INVALID_PLANNER", 404)
        events = client.plan_events(room_plan(map={"kind": "builtin", "name": "atlantis"}))
        assert isinstance(next(events), Accepted)
        with pytest.raises(WayplanError) as inside:  # the stream's error event
            next(events)
        assert inside.value.code == "MAP_NOT_FOUND" and inside.value.http_status is None

    async def refused() -> None:
        async with AsyncHttpClient(http_server.url) as async_client:
            async for _ in async_client.plan_events(room_plan(planner="teleport")):
                pass

    with pytest.raises(WayplanError) as asynchronous:
        asyncio.run(refused())
    assert asynchronous.value.code == "INVALID_PLANNER"


def test_closing_an_iterator_early_ends_the_stream(http_server: BackgroundServer) -> None:
    realtime = room_plan(commands={"rate_hz": 20, "max_linear_speed": 1.0, "realtime": True})
    with httpx.Client(base_url=http_server.url) as http, HttpClient(http_server.url) as client:
        events = client.plan_events(realtime)
        assert isinstance(next(events), Accepted)
        assert any(isinstance(item, TimedTwist) for item in events)  # stops at the first
        assert open_streams(http) == 1
        events.close()
        assert none_open_within(http, 2.0)

        async def first_command() -> None:
            async with AsyncHttpClient(http_server.url) as async_client:
                stream = async_client.plan_events(realtime)
                async for item in stream:
                    if isinstance(item, TimedTwist):
                        break
                assert open_streams(http) == 1
                await stream.aclose()

        asyncio.run(first_command())
        assert none_open_within(http, 2.0)
