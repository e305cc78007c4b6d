"""Behaviour under load: concurrent large plans, a full pool, a client that goes away."""

from __future__ import annotations

import asyncio
import time
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import TimeoutError as FuturesTimeout

import httpx
import pytest

from wayplan.server import BackgroundServer
from wayplan.settings import WayplanSettings

from .conftest import GatedEngine, assert_same_plan, grid_spec, random_occupancy

BIG = 1000


def test_32_concurrent_plans_on_a_1000x1000_map(live: BackgroundServer, direct_plan) -> None:
    spec = grid_spec(random_occupancy(BIG, BIG, density=0.2, seed=3), encoding="base64")
    goals = [[BIG - 1, BIG - 1], [BIG - 1, 0], [0, BIG - 1], [BIG // 2, BIG // 2 + 1]]
    bodies = [
        {
            "map": spec,
            "start": {"cell": [0, 0]},
            "goal": {"cell": goals[i % 4]},
            "planner": ("astar", "dijkstra")[i % 2],
        }
        for i in range(32)
    ]
    expected = {(b["planner"], tuple(b["goal"]["cell"])): direct_plan(b) for b in bodies[:8]}

    async def run_all() -> list[httpx.Response]:
        async with httpx.AsyncClient(base_url=live.url, timeout=120.0) as session:
            return await asyncio.gather(*(session.post("/v1/plan", json=b) for b in bodies))

    replies = asyncio.run(run_all())
    for body, reply in zip(bodies, replies, strict=True):
        assert reply.status_code == 200, reply.text
        assert_same_plan(reply.json(), expected[(body["planner"], tuple(body["goal"]["cell"]))])


def _small_plan() -> dict:
    return {
        "map": grid_spec(random_occupancy(32, 32)),
        "start": {"cell": [0, 0]},
        "goal": {"cell": [31, 31]},
    }


def test_full_pool_replies_busy_at_once_and_recovers() -> None:
    settings = WayplanSettings(zenoh_enabled=False, workers=1, queue_length=1)
    engine = GatedEngine(settings)
    with (
        BackgroundServer(settings, engine=engine, ready=False) as server,
        ThreadPoolExecutor(8) as threads,
    ):

        def post(_: object = None) -> httpx.Response:
            return httpx.post(server.url + "/v1/plan", json=_small_plan(), timeout=30.0)

        held = [threads.submit(post)]
        assert engine.started.acquire(timeout=10)  # the one worker is taken
        deadline = time.monotonic() + 10
        while True:  # a request is either queued (held) or BUSY once the queue is full
            future = threads.submit(post)
            try:
                probe = future.result(timeout=1.0)
                break
            except FuturesTimeout:
                held.append(future)
            assert time.monotonic() < deadline
        assert len(held) == 2, "the queue should hold exactly one request"
        started = time.perf_counter()
        extra = list(threads.map(post, range(6)))
        elapsed = time.perf_counter() - started
        for reply in [probe, *extra]:
            assert reply.status_code == 503
            assert reply.json()["error"]["code"] == "BUSY"
            assert int(reply.headers["retry-after"]) >= 1
        assert elapsed < 2.0, f"BUSY took {elapsed:.2f} s"
        engine.gate.set()
        for future in held:
            reply = future.result(timeout=30)
            assert reply.status_code == 200 and reply.json()["status"] == "SUCCEEDED"
        after = post()
        assert after.status_code == 200 and after.json()["status"] == "SUCCEEDED"
        assert httpx.get(server.url + "/healthz").status_code == 200


def test_client_disconnect_cancels_the_work() -> None:
    settings = WayplanSettings(zenoh_enabled=False, workers=1, queue_length=0)
    engine = GatedEngine(settings)
    with BackgroundServer(settings, engine=engine, ready=False) as server:
        with pytest.raises(httpx.ReadTimeout):
            httpx.post(server.url + "/v1/plan", json=_small_plan(), timeout=0.5)
        assert engine.started.acquire(timeout=5)
        assert engine.canceled.wait(timeout=5), "the plan kept running after the client left"
        engine.gate.set()
        # The slot is free again: a new request is served.
        deadline = time.monotonic() + 5
        while (
            reply := httpx.post(server.url + "/v1/plan", json=_small_plan())
        ).status_code == 503 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert reply.status_code == 200 and reply.json()["status"] == "SUCCEEDED"
