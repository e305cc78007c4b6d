"""Replicas in separate processes (``wayplan serve --no-http``): load spreading, failover,
robot-channel ownership and shutdown on signals.

The test process runs a plain peer (the "hub") that the replicas connect to; every
endpoint is on 127.0.0.1 with multicast scouting off. Each replica is stopped in
teardown by its own pid.
"""

from __future__ import annotations

import json
import threading
import time
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from wayplan.engine import Engine
from wayplan.models import PlanRequest
from wayplan.settings import WayplanSettings
from wayplan.transports.zenoh.protocol import owner
from wayplan_client import ZenohClient

from .zenoh_harness import (
    DEMO_PLAN,
    LivelinessWatch,
    Mailbox,
    ReplicaProcess,
    big_plan,
    endpoint,
    open_peer,
    replies,
    start_stream,
)

START_TIMEOUT_S = 60.0


class Cluster:
    def __init__(self, log_dir: Path) -> None:
        self.hub_endpoint = endpoint()
        self.hub = open_peer(listen=[self.hub_endpoint])
        self.watch = LivelinessWatch(self.hub)
        self.log_dir = log_dir
        self.replicas: dict[str, ReplicaProcess] = {}

    def start(self, *ids: str) -> None:
        for rid in ids:
            self.replicas[rid] = ReplicaProcess(rid, [self.hub_endpoint], self.log_dir)
        if not self.watch.wait(lambda alive: set(ids) <= alive, START_TIMEOUT_S):
            logs = "\n".join(r.log_text()[-2000:] for r in self.replicas.values())
            raise AssertionError(f"replicas {ids} never declared their tokens:\n{logs}")

    def client(self, **options) -> ZenohClient:
        return ZenohClient(self.hub_endpoint, **options)

    def close(self) -> None:
        for replica in self.replicas.values():
            replica.stop()
        self.watch.close()
        self.hub.close()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    running = Cluster(tmp_path_factory.mktemp("replicas"))
    try:
        running.start("a", "b")
        yield running
    finally:
        running.close()
    for replica in running.replicas.values():
        assert replica.process.poll() is not None, f"replica {replica.replica_id} still runs"


@pytest.fixture(scope="module")
def expected() -> dict:
    engine = Engine(WayplanSettings(zenoh_enabled=False))
    return engine.plan(PlanRequest.model_validate(DEMO_PLAN)).model_dump(mode="json")


def _same(result, expected: dict) -> bool:
    return (
        result.status.value == "SUCCEEDED"
        and result.model_dump(mode="json")["path"] == (expected["path"])
    )


def test_queries_spread_over_replicas(cluster: Cluster, expected: dict) -> None:
    with cluster.client(timeout_s=10.0) as client:
        assert client.wait_for_replicas(2, 10.0), client.replicas()
        with ThreadPoolExecutor(4) as threads:
            results = list(threads.map(lambda _: client.plan(DEMO_PLAN), range(100)))
        assert all(_same(r, expected) for r in results)
        counts = client.answered
    assert sum(counts.values()) == 100
    assert counts["a"] >= 30 and counts["b"] >= 30, counts


def test_robot_request_is_handled_by_exactly_one_replica(cluster: Cluster) -> None:
    robots = [f"bot{i}" for i in range(8)]
    owners = {robot: owner(robot, ["a", "b"]) for robot in robots}
    assert set(owners.values()) == {"a", "b"}  # both replicas own some of these robots
    boxes = {robot: Mailbox(cluster.hub, robot) for robot in robots}
    try:
        for robot in robots:
            cluster.hub.put(
                f"wayplan/robot/{robot}/plan/request",
                json.dumps({**DEMO_PLAN, "request_id": f"{robot}-req"}),
            )
        for robot, box in boxes.items():
            statuses = box.wait_final(f"{robot}-req")
            assert [s.status for s in statuses] == ["ACCEPTED", "SUCCEEDED"], statuses
            assert {s.replica for s in statuses} == {owners[robot]}
        # A duplicate would come from the other replica at about the same time; flush
        # each channel with a second request and check nothing else arrived for the first.
        for robot in robots:
            cluster.hub.put(
                f"wayplan/robot/{robot}/plan/request",
                json.dumps({**DEMO_PLAN, "request_id": f"{robot}-again"}),
            )
        for robot, box in boxes.items():
            assert [s.status for s in box.wait_final(f"{robot}-again")][-1] == "SUCCEEDED"
            assert Counter(p.request_id for p in box.wait_path(f"{robot}-again")) == {
                f"{robot}-req": 1,
                f"{robot}-again": 1,
            }
            assert len([s for s in box.status if s.request_id == f"{robot}-req"]) == 2
    finally:
        for box in boxes.values():
            box.close()


def test_plain_get_on_shared_key_reaches_one_replica(cluster: Cluster) -> None:
    """``complete=True``: Zenoh routes a shared-key query to one replica, not all."""
    stream = replies(cluster.hub, "wayplan/plan", DEMO_PLAN)  # ConsolidationMode.NONE
    assert [r["kind"] for r in stream] == ["accepted", "result"]


def test_killing_a_replica_loses_no_query(cluster: Cluster, expected: dict) -> None:
    """SIGKILL replica a in the middle of 60 concurrent queries; b answers the rest."""
    victim = cluster.replicas["a"]
    done = Counter()
    halfway = threading.Event()
    lock = threading.Lock()

    with cluster.client(timeout_s=10.0) as client:
        assert client.wait_for_replicas(2, 10.0)

        def one(_: int):
            result = client.plan(DEMO_PLAN)
            with lock:
                done["n"] += 1
                if done["n"] >= 15:
                    halfway.set()
            return result

        with ThreadPoolExecutor(4) as threads:
            pending = [threads.submit(one, i) for i in range(60)]
            assert halfway.wait(30.0)
            victim.kill()
            results = [future.result(timeout=60.0) for future in pending]
        assert all(_same(r, expected) for r in results)
        assert client.answered["b"] >= 30
    assert cluster.watch.wait(lambda alive: "a" not in alive, 15.0), "a's token is still up"
    assert "a" in cluster.watch.gone
    assert victim.process.returncode == -9


def test_sigterm_finishes_in_flight_work_and_exits(tmp_path: Path) -> None:
    cluster = Cluster(tmp_path)
    try:
        cluster.start("c")
        got, accepted, done = start_stream(cluster.hub, "wayplan/replica/c/plan", big_plan())
        assert accepted.wait(20.0), got
        began = time.monotonic()
        code = cluster.replicas["c"].terminate(timeout_s=10.0)
        stopped_in = time.monotonic() - began
        assert code == 0, cluster.replicas["c"].log_text()[-3000:]
        assert stopped_in < 5.0
        assert done.wait(5.0)
        assert got[-1][0] == "result" and json.loads(got[-1][1])["status"] == "SUCCEEDED"
        assert cluster.watch.wait(lambda alive: "c" not in alive, 5.0)
        assert replies(cluster.hub, "wayplan/replica/c/plan", DEMO_PLAN, timeout=1.0) == []
        log = cluster.replicas["c"].log_text()
        assert "zenoh replica c closed" in log
    finally:
        cluster.close()


def test_sigint_stops_an_idle_replica(tmp_path: Path) -> None:
    cluster = Cluster(tmp_path)
    try:
        cluster.start("d")
        replica = cluster.replicas["d"]
        began = time.monotonic()
        replica.process.send_signal(2)  # SIGINT, to our own child's pid
        assert replica.process.wait(timeout=10.0) == 0
        assert time.monotonic() - began < 3.0
        assert cluster.watch.wait(lambda alive: "d" not in alive, 5.0)
    finally:
        cluster.close()
