"""The Zenoh transport over real sessions on 127.0.0.1, driven by plain zenoh-python.

Nothing here uses ``wayplan_client``: every query is a plain ``session.get`` built
from ``docs/zenoh.md``, so the tests check the protocol a robot would see.
"""

from __future__ import annotations

import itertools
import json
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import zenoh

from wayplan.engine import Engine
from wayplan.errors import PlanStatus
from wayplan.models import (
    ErrorReply,
    PlannerInfo,
    PlanRequest,
    PlanResult,
    ValidatePathRequest,
    ValidatePathResult,
)
from wayplan.server import BackgroundServer
from wayplan.settings import WayplanSettings
from wayplan.transports.zenoh.protocol import Accepted, Progress

from .ros_messages import equivalent_spec, occupancy_grid_message, room
from .zenoh_harness import (
    DEMO,
    DEMO_PLAN,
    NONE,
    REPO_ROOT,
    GatedEngine,
    InProcessReplica,
    LivelinessWatch,
    Mailbox,
    big_plan,
    endpoint,
    open_peer,
    replica_settings,
    replies,
    result_of,
    session_seeing,
    start_stream,
)

MiB = 1024 * 1024
GRAPH = {
    "kind": "graph",
    "nodes": [{"id": n, "x": float(i % 3), "y": float(i // 3)} for i, n in enumerate("abcdef")],
    "edges": [
        {"from": "a", "to": "b", "cost": 1.0},
        {"from": "b", "to": "c", "cost": 1.0},
        {"from": "a", "to": "d", "cost": 1.5},
        {"from": "d", "to": "e", "cost": 1.0},
        {"from": "e", "to": "f", "cost": 1.0},
        {"from": "c", "to": "f", "cost": 2.5},
    ],
}
TIMING = ("planning_time_ms",)


def without(body: dict[str, Any], *names: str) -> dict[str, Any]:
    return {k: v for k, v in body.items() if k not in names}


# ------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def replica() -> Iterator[InProcessReplica]:
    settings = replica_settings("solo", max_body_bytes=8 * MiB, max_cells=5_000_000)
    with InProcessReplica(settings) as running:
        running.engine.warmup()
        yield running


@pytest.fixture(scope="module")
def session(replica: InProcessReplica) -> Iterator[zenoh.Session]:
    with session_seeing(replica) as plain:
        yield plain


@pytest.fixture(scope="module")
def large_plan() -> dict[str, Any]:
    return big_plan()


# ----------------------------------------------------- the documented get


def test_plain_get_follows_the_docs(session: zenoh.Session, replica: InProcessReplica) -> None:
    expected = replica.engine.plan(PlanRequest.model_validate(DEMO_PLAN))
    # Default consolidation: Zenoh delivers only the last reply, the result.
    plain = replies(session, "wayplan/plan", DEMO_PLAN, consolidation=None)
    assert [r["kind"] for r in plain] == ["result"]
    result = PlanResult.model_validate_json(plain[0]["body"])
    assert result.status == PlanStatus.SUCCEEDED
    assert result.path == expected.path and result.cost == expected.cost
    # ConsolidationMode.NONE: the whole stream, each reply marked by its attachment.
    for key in ("wayplan/plan", "wayplan/replica/solo/plan"):
        stream = replies(session, key, DEMO_PLAN, encoding=zenoh.Encoding.APPLICATION_JSON)
        assert [r["kind"] for r in stream] == ["accepted", "result"]
        assert {r["replica"] for r in stream} == {"solo"}
        assert {r["encoding"] for r in stream} == {"application/json"}
        assert {r["key"] for r in stream} == {key}
        accepted = Accepted.model_validate_json(stream[0]["body"])
        final = PlanResult.model_validate_json(stream[1]["body"])
        assert accepted.request_id == final.request_id and accepted.planner == "astar"
        assert final.path == expected.path


def test_planners_and_validate_path(session: zenoh.Session, replica: InProcessReplica) -> None:
    listed = replies(session, "wayplan/planners")
    assert [r["kind"] for r in listed] == ["result"]
    infos = [PlannerInfo.model_validate(p) for p in json.loads(listed[0]["body"])]
    assert infos == replica.engine.planners()
    body = {"map": DEMO, "cells": [[5, 5], [6, 6], [0, 0]]}
    checked = replies(session, "wayplan/validate-path", body)
    assert ValidatePathResult.model_validate(result_of(checked)) == (
        replica.engine.validate_path(ValidatePathRequest.model_validate(body))
    )


# ------------------------------------------- the same answers as over HTTP


@pytest.fixture(scope="module")
def dual() -> Iterator[tuple[BackgroundServer, zenoh.Session, Engine]]:
    """The full service (HTTP app whose lifespan runs the Zenoh transport) in-process."""
    settings = WayplanSettings(
        zenoh_enabled=True,
        zenoh_listen=[endpoint()],
        replica_id="dual",
        workers=2,
        queue_length=16,
        shutdown_grace_s=2.0,
    )
    with BackgroundServer(settings) as server:
        plain = open_peer(connect=settings.zenoh_listen)
        watch = LivelinessWatch(plain)
        try:
            assert watch.wait(lambda alive: "dual" in alive, 10.0), "dual token never seen"
        finally:
            watch.close()
        yield server, plain, Engine(settings)
        plain.close()


def _every_planner_request() -> list[tuple[str, str]]:
    engine = Engine(WayplanSettings(zenoh_enabled=False))
    return [(p.name, kind) for p in engine.planners() for kind in p.map_kinds]


@pytest.mark.parametrize(("planner", "map_kind"), _every_planner_request())
def test_plan_over_zenoh_equals_http(dual, planner: str, map_kind: str) -> None:
    server, plain, engine = dual
    if map_kind == "grid":
        body = {**DEMO_PLAN, "planner": planner, "request_id": f"eq-{planner}"}
    else:
        body = {
            "map": GRAPH,
            "start": {"node": "a"},
            "goal": {"node": "f"},
            "planner": planner,
            "request_id": f"eq-{planner}-graph",
        }
    over_http = httpx.post(f"{server.url}/v1/plan", json=body, timeout=30.0)
    assert over_http.status_code == 200, over_http.text
    over_zenoh = result_of(replies(plain, "wayplan/replica/dual/plan", body))
    assert without(over_zenoh, *TIMING) == without(over_http.json(), *TIMING)
    direct = engine.plan(PlanRequest.model_validate(body)).model_dump(mode="json")
    assert without(over_zenoh, *TIMING) == without(direct, *TIMING)
    assert over_zenoh["status"] == "SUCCEEDED"


def test_errors_and_catalogue_equal_http(dual) -> None:
    server, plain, _ = dual
    listed = replies(plain, "wayplan/planners")
    assert json.loads(listed[-1]["body"]) == httpx.get(f"{server.url}/v1/planners").json()
    body = {"map": DEMO, "poses": [{"x": 0.3, "y": 0.3}, {"x": 0.0, "y": 0.0}]}
    checked = replies(plain, "wayplan/validate-path", body)
    assert result_of(checked) == httpx.post(f"{server.url}/v1/validate-path", json=body).json()
    for bad in (
        {**DEMO_PLAN, "planner": "nope"},
        {**DEMO_PLAN, "map": {"kind": "builtin", "name": "nope"}},
        {"map": DEMO},
    ):
        over_http = httpx.post(f"{server.url}/v1/plan", json=bad)
        over_zenoh = replies(plain, "wayplan/plan", bad)
        assert not over_zenoh[-1]["ok"]
        assert json.loads(over_zenoh[-1]["body"]) == over_http.json()
    ready = httpx.get(f"{server.url}/readyz").json()
    assert ready["zenoh"] == "up"


# ------------------------------------------------------------- streaming


def test_stream_kinds_arrive_in_order(session: zenoh.Session, large_plan) -> None:
    stream = replies(session, "wayplan/plan", large_plan)
    kinds = [r["kind"] for r in stream]
    assert kinds[0] == "accepted" and kinds[-1] == "result", kinds
    assert set(kinds[1:-1]) == {"progress"}, kinds  # at least one progress, nothing else
    progress = [Progress.model_validate_json(r["body"]) for r in stream[1:-1]]
    expanded = [p.expanded for p in progress]
    assert expanded == sorted(expanded) and len(set(expanded)) == len(expanded)
    gaps = [b.elapsed_ms - a.elapsed_ms for a, b in itertools.pairwise(progress)]
    assert all(gap >= 90.0 for gap in gaps), gaps  # bounded rate: one per 100 ms at most
    result = PlanResult.model_validate_json(stream[-1]["body"])
    assert result.status == PlanStatus.SUCCEEDED and result.expanded >= expanded[-1]
    assert {p.request_id for p in progress} == {result.request_id}


# ------------------------------------------------------- malformed input


def _grid(width: int, height: int, data: Any) -> dict[str, Any]:
    return {
        **DEMO_PLAN,
        "map": {"kind": "occupancy_grid", "width": width, "height": height, "data": data},
    }


MALFORMED = [
    ("not-json", "plan", b"{plan: please", None, "INVALID_REQUEST"),
    ("not-utf8", "plan", b"\xff\xfe\x00{", None, "INVALID_REQUEST"),
    ("empty", "plan", b"", None, "INVALID_REQUEST"),
    ("json-array", "plan", b"[1, 2]", None, "INVALID_REQUEST"),
    ("missing-fields", "plan", {"map": DEMO}, None, "INVALID_REQUEST"),
    ("unknown-field", "plan", {**DEMO_PLAN, "speed": 3}, None, "INVALID_REQUEST"),
    ("bad-options", "plan", {**DEMO_PLAN, "options": {"connectivity": 5}}, None, "INVALID_REQUEST"),
    ("wrong-encoding", "plan", DEMO_PLAN, "image/png", "INVALID_REQUEST"),
    ("unknown-planner", "plan", {**DEMO_PLAN, "planner": "teleport"}, None, "INVALID_PLANNER"),
    (
        "unknown-builtin",
        "plan",
        {**DEMO_PLAN, "map": {"kind": "builtin", "name": "moon"}},
        None,
        "MAP_NOT_FOUND",
    ),
    ("bad-map", "plan", _grid(4, 4, [0, 0, 0]), None, "INVALID_MAP"),
    ("map-too-large", "plan", _grid(3000, 3000, "AAAA"), None, "MAP_TOO_LARGE"),
    ("huge", "plan", b" " * (9 * MiB), None, "PAYLOAD_TOO_LARGE"),
    ("validate-wrong", "validate-path", {"map": DEMO}, None, "INVALID_REQUEST"),
]


@pytest.mark.parametrize(
    ("service", "payload", "encoding", "code"),
    [m[1:] for m in MALFORMED],
    ids=[m[0] for m in MALFORMED],
)
def test_malformed_payload_gets_an_error_reply(
    session: zenoh.Session, service: str, payload: Any, encoding: str | None, code: str
) -> None:
    extra = {"encoding": zenoh.Encoding(encoding)} if encoding else {}
    got = replies(session, f"wayplan/{service}", payload, **extra)
    assert got and not got[-1]["ok"], got
    error = ErrorReply.model_validate_json(got[-1]["body"])
    assert error.error.code == code, error
    assert got[-1]["encoding"] == "application/json"
    # Only a map problem can follow "accepted"; everything else fails before it.
    assert [r["kind"] for r in got[:-1]] == (
        ["accepted"] if code.startswith("MAP_") or code == "INVALID_MAP" else []
    )
    # ... and the session keeps serving.
    assert result_of(replies(session, "wayplan/plan", DEMO_PLAN))["status"] == "SUCCEEDED"


# ------------------------------------------------------------ busy, slow


def test_full_pool_answers_busy_at_once() -> None:
    settings = replica_settings("tiny", workers=1, queue_length=0)
    engine = GatedEngine(settings)
    with InProcessReplica(settings, engine=engine) as tiny:
        plain = open_peer(connect=[tiny.endpoint])
        try:
            first: list[dict[str, Any]] = []
            worker = threading.Thread(
                target=lambda: first.extend(replies(plain, "wayplan/replica/tiny/plan", DEMO_PLAN))
            )
            worker.start()
            assert engine.started.wait(10.0)
            began = time.monotonic()
            busy = replies(plain, "wayplan/replica/tiny/plan", DEMO_PLAN)
            assert time.monotonic() - began < 1.0
            assert ErrorReply.model_validate_json(busy[-1]["body"]).error.code == "BUSY"
            engine.gate.set()
            worker.join(20.0)
            assert result_of(first)["status"] == "SUCCEEDED"
            # The worker frees its slot just after its last reply is out.
            assert tiny.transport.wait_idle(5.0)
            again = replies(plain, "wayplan/replica/tiny/plan", DEMO_PLAN)
            assert result_of(again)["status"] == "SUCCEEDED"
        finally:
            engine.gate.set()
            plain.close()


def test_slow_client_does_not_delay_others(
    session: zenoh.Session, replica: InProcessReplica
) -> None:
    """A client that asks for multi-megabyte replies and never reads them.

    Its replies cannot leave (its link is full), so without the DROP override each
    stuck reply would hold a worker for 5 s and every other client would wait.
    """
    slow = open_peer(connect=[replica.endpoint])
    try:
        fat = json.dumps(big_plan("grassfire", 1000, options={"return_field": True}))
        unread = [
            slow.get(
                "wayplan/plan",
                zenoh.handlers.FifoChannel(1),
                payload=fat,
                consolidation=NONE,
                timeout=3.0,
            )
            for _ in range(6)
        ]
        # While the slow client's work is still queued, another client is answered ...
        began = time.monotonic()
        assert result_of(replies(session, "wayplan/plan", DEMO_PLAN))["status"] == "SUCCEEDED"
        first = time.monotonic() - began
        # ... the workers finish (planning, then replies dropped) instead of hanging ...
        assert replica.transport.wait_idle(10.0), "workers stuck on a client that never reads"
        # ... and with the slow client still not reading, others see normal latency.
        latencies = []
        for _ in range(20):
            began = time.monotonic()
            assert result_of(replies(session, "wayplan/plan", DEMO_PLAN))["status"] == "SUCCEEDED"
            latencies.append(time.monotonic() - began)
        # A worker stuck on the slow client costs 5 s (Zenoh's block/wait_before_close);
        # 1 s tells that apart from normal latency even on a loaded 2-core CI machine.
        assert first < 5.0, first
        assert max(latencies) < 1.0, latencies
    finally:
        # Read now, so the slow session's receive thread is free to close; each get
        # ends by its timeout at the latest.
        drained = [len(list(handler)) for handler in unread]
        slow.close()
    assert all(count >= 1 for count in drained), drained


# --------------------------------------------------------- robot channel


def test_robot_channel_round_trip(session: zenoh.Session, replica: InProcessReplica) -> None:
    box = Mailbox(session, "r1")
    try:
        session.put(
            "wayplan/robot/r1/plan/request",
            json.dumps({**DEMO_PLAN, "request_id": "trip-1"}),
            encoding=zenoh.Encoding.APPLICATION_JSON,
        )
        statuses = box.wait_final("trip-1")
        assert [s.status for s in statuses] == ["ACCEPTED", "SUCCEEDED"], statuses
        assert {s.replica for s in statuses} == {"solo"}
        assert {s.robot_id for s in statuses} == {"r1"}
        assert [p.request_id for p in box.wait_path("trip-1")] == ["trip-1"]
        expected = replica.engine.plan(PlanRequest.model_validate(DEMO_PLAN))
        assert box.path[0].path == expected.path

        session.put(
            "wayplan/robot/r1/plan/request", json.dumps({"map": DEMO, "request_id": "bad-1"})
        )
        bad = box.wait_final("bad-1")
        assert [s.status for s in bad] == ["INVALID_REQUEST"], bad
        assert bad[0].details and bad[0].message

        unknown = {**DEMO_PLAN, "planner": "teleport", "request_id": "bad-2"}
        session.put("wayplan/robot/r1/plan/request", json.dumps(unknown))
        refused = box.wait_final("bad-2")
        assert [s.status for s in refused] == ["INVALID_PLANNER"], refused
        assert "astar" in refused[0].message
        assert [p.request_id for p in box.path] == ["trip-1"]  # no path for a bad request
    finally:
        box.close()


# -------------------------------------------------------------- shutdown


@pytest.mark.parametrize(("grace_s", "status"), [(5.0, "SUCCEEDED"), (0.05, "CANCELED")])
def test_close_finishes_or_cancels_in_flight(large_plan, grace_s: float, status: str) -> None:
    rid = f"closing{int(grace_s * 100)}"
    with InProcessReplica(replica_settings(rid)) as closing:
        plain = open_peer(connect=[closing.endpoint])
        watch = LivelinessWatch(plain)
        try:
            assert watch.wait(lambda alive: rid in alive, 10.0)
            got, accepted, done = start_stream(plain, f"wayplan/replica/{rid}/plan", large_plan)
            assert accepted.wait(15.0)
            began = time.monotonic()
            closing.transport.close(grace_s=grace_s)
            assert time.monotonic() - began < grace_s + 3.0
            assert done.wait(10.0)
            assert got[-1][0] == "result", got
            assert json.loads(got[-1][1])["status"] == status
            assert not closing.transport.is_up
            assert watch.wait(lambda alive: rid not in alive, 10.0), "token still declared"
            assert replies(plain, f"wayplan/replica/{rid}/plan", DEMO_PLAN, timeout=2.0) == []
        finally:
            watch.close()
            plain.close()


def test_docs_python_example_runs_as_written(replica: InProcessReplica, capsys) -> None:
    """The plain zenoh-python example of docs/zenoh.md, pointed at this replica."""
    text = (REPO_ROOT / "docs" / "zenoh.md").read_text()
    block = text.split("zenoh-python, no Wayplan code:", 1)[1].split("```python", 1)[1]
    code = block.split("```", 1)[0].replace("tcp/127.0.0.1:7447", replica.endpoint)
    exec(compile(code, "docs/zenoh.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["accepted", "result"], lines
    assert '"status":"SUCCEEDED"' in lines[1]


def test_a_config_file_gets_the_slow_client_protection_unless_it_sets_its_own(
    tmp_path,
) -> None:
    from wayplan.transports.zenoh.config import build_config, service_defaults

    bare = tmp_path / "bare.json5"
    bare.write_text("{ mode: 'peer', scouting: { multicast: { enabled: false } } }\n")
    config = build_config(replica_settings("filed", zenoh_config_file=str(bare)))

    def set_fields(value):  # Zenoh fills unset fields of a rule in as null
        if isinstance(value, dict):
            return {k: set_fields(v) for k, v in value.items() if v is not None}
        return [set_fields(v) for v in value] if isinstance(value, list) else value

    for key, value in service_defaults("wayplan").items():
        assert set_fields(json.loads(config.get_json(key))) == value, key
    own = tmp_path / "own.json5"
    own.write_text(
        "{ mode: 'peer', qos: { network: [ { messages: ['put'], flows: ['egress'],\n"
        "  overwrite: { priority: 'data_high' } } ] },\n"
        "  transport: { link: { tx: { queue: { congestion_control: { drop: {\n"
        "    wait_before_drop: 5000 } } } } } } }\n"
    )
    config = build_config(replica_settings("filed", zenoh_config_file=str(own)))
    rules = json.loads(config.get_json("qos/network"))
    assert len(rules) == 1 and rules[0]["messages"] == ["put"]
    wait = "transport/link/tx/queue/congestion_control/drop/wait_before_drop"
    assert json.loads(config.get_json(wait)) == 5000


def test_zenoh_config_file_replaces_the_session_settings(tmp_path) -> None:
    listen = endpoint()
    config = tmp_path / "zenoh.json5"
    config.write_text(
        "{ mode: 'peer', listen: { endpoints: ['" + listen + "'] },\n"
        "  // the settings' own listen endpoint is not used\n"
        "  scouting: { multicast: { enabled: false } } }\n"
    )
    settings = replica_settings("filed", zenoh_config_file=str(config))
    assert settings.zenoh_listen != [listen]
    with InProcessReplica(settings):
        plain = open_peer(connect=[listen])
        try:
            got = replies(plain, "wayplan/replica/filed/plan", DEMO_PLAN)
            assert result_of(got)["status"] == "SUCCEEDED"
        finally:
            plain.close()


def test_occupancy_grid_message_over_zenoh(
    session: zenoh.Session, replica: InProcessReplica
) -> None:
    """A nav_msgs/OccupancyGrid message as ROS dumps it, no ``kind``, over a real session."""
    values = room()
    where = {"resolution": 0.1, "x": -2.0, "y": 1.5, "yaw": 0.6}
    request = {"start": {"cell": [3, 3]}, "goal": {"cell": [30, 30]}}
    message = occupancy_grid_message(values, **where)
    got = PlanResult.model_validate(
        result_of(replies(session, "wayplan/plan", {**request, "map": message}))
    )
    expected = replica.engine.plan(
        PlanRequest.model_validate({**request, "map": equivalent_spec(values, **where)})
    )
    assert got.status == PlanStatus.SUCCEEDED and got.path.cells == expected.path.cells
    assert got.cost == expected.cost
    rolled = {"orientation": {"x": 1.0, "w": 0.0}}  # half a turn about x: upside down
    tilted = {**message, "info": {**message["info"], "origin": rolled}}
    refused = replies(session, "wayplan/plan", {**request, "map": tilted})[-1]
    assert not refused["ok"], refused
    error = ErrorReply.model_validate_json(refused["body"]).error
    assert error.code == "INVALID_MAP" and "not planar" in error.message
    assert [d.loc for d in error.details] == [["map", "info", "origin", "orientation"]]
