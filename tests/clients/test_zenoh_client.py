"""ZenohClient against real replicas on 127.0.0.1: typed results, streams, errors, failover."""

from __future__ import annotations

import time

import pytest
from transports.zenoh_harness import (
    DEMO,
    DEMO_PLAN,
    GatedEngine,
    InProcessReplica,
    big_plan,
    endpoint,
    open_peer,
    replica_settings,
)

from wayplan.errors import PlanStatus
from wayplan.models import PlanRequest
from wayplan_client import (
    UNAVAILABLE,
    Accepted,
    PlannerInfo,
    PlanResult,
    Progress,
    ValidatePathResult,
    WayplanError,
    ZenohClient,
)


@pytest.fixture(scope="module")
def client(zenoh_replica: InProcessReplica):
    with ZenohClient(zenoh_replica.endpoint, timeout_s=20.0) as zc:
        assert zc.wait_for_replicas(1, 10.0)
        yield zc


def test_methods_return_typed_results(client: ZenohClient, reference_engine) -> None:
    assert client.replicas() == ["zc"]
    expected = reference_engine.plan(PlanRequest.model_validate(DEMO_PLAN))
    before = client.answered["zc"]
    for result in (
        client.plan(DEMO_PLAN),
        client.plan(PlanRequest.model_validate(DEMO_PLAN)),
        client.plan(**DEMO_PLAN),
    ):
        assert isinstance(result, PlanResult)
        assert result.status == PlanStatus.SUCCEEDED and result.path == expected.path
    assert client.answered["zc"] == before + 3
    checked = client.validate_path(map=DEMO, cells=[[5, 5], [0, 0]])
    assert isinstance(checked, ValidatePathResult) and checked.invalid_indices == [1]
    planners = client.planners()
    assert all(isinstance(p, PlannerInfo) for p in planners)
    assert planners == reference_engine.planners()


def test_plan_stream_yields_typed_kinds_in_order(client: ZenohClient) -> None:
    items = list(client.plan_stream(big_plan()))
    assert isinstance(items[0], Accepted) and items[0].replica == "zc"
    assert isinstance(items[-1], PlanResult) and items[-1].status == PlanStatus.SUCCEEDED
    middle = items[1:-1]
    assert middle and all(isinstance(item, Progress) for item in middle)
    assert items[-1].request_id == items[0].request_id


@pytest.mark.parametrize(
    ("body", "code"),
    [
        ({**DEMO_PLAN, "planner": "teleport"}, "INVALID_PLANNER"),
        ({**DEMO_PLAN, "map": {"kind": "builtin", "name": "moon"}}, "MAP_NOT_FOUND"),
        ({"map": DEMO}, "INVALID_REQUEST"),
    ],
)
def test_error_replies_raise_wayplan_error(client: ZenohClient, body, code: str) -> None:
    with pytest.raises(WayplanError) as caught:
        client.plan(body)
    assert caught.value.code == code and caught.value.replica == "zc"
    assert caught.value.message


def test_stream_raises_after_accepted_for_a_map_error(client: ZenohClient) -> None:
    seen = []
    with pytest.raises(WayplanError) as caught:
        for item in client.plan_stream({**DEMO_PLAN, "map": {"kind": "builtin", "name": "x"}}):
            seen.append(item)
    assert caught.value.code == "MAP_NOT_FOUND"
    assert [type(item) for item in seen] == [Accepted]


def test_no_replica_is_unavailable() -> None:
    hub_endpoint = endpoint()
    hub = open_peer(listen=[hub_endpoint])
    try:
        with ZenohClient(hub_endpoint, timeout_s=1.0, discovery_timeout_s=0.3) as lonely:
            began = time.monotonic()
            with pytest.raises(WayplanError) as caught:
                lonely.plan(DEMO_PLAN)
            assert caught.value.code == UNAVAILABLE
            assert time.monotonic() - began < 3.0
    finally:
        hub.close()


def _pair(gated_id: str, gated_settings: dict):
    hub_endpoint = endpoint()
    hub = open_peer(listen=[hub_endpoint])
    gated_cfg = replica_settings(gated_id, connect=[hub_endpoint], **gated_settings)
    gated = InProcessReplica(gated_cfg, engine=GatedEngine(gated_cfg))
    healthy = InProcessReplica(replica_settings("healthy", connect=[hub_endpoint]))
    return hub, hub_endpoint, gated, healthy


def test_busy_replica_is_skipped() -> None:
    hub, hub_endpoint, gated, healthy = _pair("busy", {"workers": 1, "queue_length": 0})
    try:
        with gated, healthy, ZenohClient(hub_endpoint, timeout_s=10.0) as client:
            assert client.wait_for_replicas(2, 10.0)
            blocker = gated.pool.submit(gated.engine.plan, PlanRequest.model_validate(DEMO_PLAN))
            assert gated.engine.started.wait(5.0)
            results = [client.plan(DEMO_PLAN) for _ in range(4)]
            assert all(r.status == PlanStatus.SUCCEEDED for r in results)
            assert client.answered == {"healthy": 4}
            gated.engine.gate.set()
            blocker.result(timeout=10.0)
    finally:
        gated.engine.gate.set()
        hub.close()


def test_replica_that_times_out_is_retried_elsewhere() -> None:
    hub, hub_endpoint, gated, healthy = _pair("stuck", {"workers": 1, "queue_length": 4})
    try:
        with gated, healthy, ZenohClient(hub_endpoint, timeout_s=1.0) as client:
            assert client.wait_for_replicas(2, 10.0)
            began = time.monotonic()
            results = [client.plan(DEMO_PLAN) for _ in range(2)]  # one goes to "stuck" first
            assert all(r.status == PlanStatus.SUCCEEDED for r in results)
            assert client.answered == {"healthy": 2}
            assert time.monotonic() - began < 5.0
            gated.engine.gate.set()
    finally:
        gated.engine.gate.set()
        hub.close()
