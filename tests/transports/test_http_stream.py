"""POST /v1/plan/stream against a live server: SSE and NDJSON read by a standard SSE
client (httpx-sse) and by plain line parsing, the events in their documented order,
commands equal to a plain plan's, realtime pacing, disconnects that free the worker,
406 and the errors before and inside a stream.

The server has one plan worker and no queue, so a plan that is served proves the
worker free, and a stream that still held it would make the next request BUSY.
"""

from __future__ import annotations

import base64
import json
import logging
import re
import statistics
import time
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
from httpx_sse import connect_sse

from wayplan.errors import PlanStatus
from wayplan.models import PlanResult, StreamDone
from wayplan.server import BackgroundServer
from wayplan.settings import WayplanSettings
from wayplan.transports.http.events import NotAcceptable, stream_format
from wayplan.transports.zenoh.protocol import Accepted, Progress

from .conftest import MiB, grid_spec
from .polling import wait_for
from .test_http import error_of

STREAM = "/v1/plan/stream"
SSE = "text/event-stream"
NDJSON = "application/x-ndjson"
# accepted, any progress, the path, any commands, then done: one letter per event.
ORDER = re.compile(r"AP*LC*D")
LETTER = {"accepted": "A", "progress": "P", "path": "L", "command": "C", "done": "D", "error": "E"}
Events = list[tuple[str, dict[str, Any]]]


@pytest.fixture(scope="module")
def server() -> Iterator[BackgroundServer]:
    settings = WayplanSettings(
        zenoh_enabled=False,
        workers=1,
        queue_length=0,
        max_body_bytes=16 * MiB,
        max_cells=10_000_000,
        max_deadline_ms=60_000,
    )
    with BackgroundServer(settings) as live:
        yield live


@pytest.fixture
def http(server: BackgroundServer) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=60.0) as session:
        yield session
        # Every test leaves the service idle: nothing planning, no stream open.
        idle = wait_for(lambda: status(session) == (0, 0), 5.0)
        assert idle is not None, status(session)


def status(http: httpx.Client) -> tuple[int, int]:
    reply = http.get("/v1/status").json()
    return reply["plans_in_flight"], reply["streams_open"]


# ------------------------------------------------------------- requests


def random_costmap(size: int, *, seed: int = 3) -> dict[str, Any]:
    """A costmap of random traversable costs: the search spreads over every cell."""
    cost = np.random.default_rng(seed).integers(1, 120, (size, size)).astype(np.uint8)
    return {
        "kind": "costmap",
        "width": size,
        "height": size,
        "resolution": 0.05,
        "encoding": "base64",
        "data": base64.b64encode(cost.tobytes()).decode(),
    }


def open_room() -> dict[str, Any]:
    return grid_spec(np.zeros((60, 80), dtype=np.int8))


COMMANDS = {"rate_hz": 20, "max_linear_speed": 1.0}


@pytest.fixture(scope="module")
def costly_plan() -> dict[str, Any]:
    """Long enough to report progress (2.25 M cells), with commands to the far corner."""
    return {
        "map": random_costmap(1500),
        "start": {"cell": [20, 20]},
        "goal": {"cell": [1480, 1480]},
        "planner": "dijkstra",
        "cost_scale": 10.0,
        "smoothing": "shortcut",
        "deadline_ms": 60_000,
        "commands": COMMANDS,
    }


@pytest.fixture(scope="module")
def reference(server: BackgroundServer, costly_plan: dict[str, Any]) -> PlanResult:
    """The same request as a plain plan."""
    with httpx.Client(base_url=server.url, timeout=60.0) as session:
        reply = session.post("/v1/plan", json=costly_plan)
    assert reply.status_code == 200, reply.text
    result = PlanResult.model_validate_json(reply.content)
    assert result.status is PlanStatus.SUCCEEDED, result.message
    assert result.commands is not None and len(result.commands.commands) > 100
    return result


def room_plan(**extra: Any) -> dict[str, Any]:
    return {
        "map": open_room(),
        "start": {"x": 0.5, "y": 0.5},
        "goal": {"x": 3.5, "y": 2.5},
        "robot": {"radius": 0.1},
        **extra,
    }


# -------------------------------------------------------------- parsing


def ndjson_lines(response: httpx.Response) -> Iterator[tuple[str, dict[str, Any]]]:
    """NDJSON by hand: one ``{"event", "data"}`` object per line."""
    assert response.headers["content-type"] == NDJSON
    for line in response.iter_lines():
        if line:
            message = json.loads(line)
            assert set(message) == {"event", "data"}
            yield message["event"], message["data"]


def sse_lines(response: httpx.Response) -> Iterator[tuple[str, dict[str, Any]]]:
    """Server-Sent Events by hand: ``field: value`` lines, a blank line ends an event."""
    assert response.headers["content-type"].split(";")[0] == SSE
    fields: dict[str, str] = {}
    for line in response.iter_lines():
        if not line:
            if fields:
                yield fields["event"], json.loads(fields["data"])
            fields = {}
            continue
        name, _, value = line.partition(":")
        assert name in ("event", "data") and name not in fields, line[:80]
        fields[name] = value.removeprefix(" ")
    assert not fields, "the stream ended inside an event"


def read(
    http: httpx.Client, body: dict[str, Any], parser: str, *, request_id: str | None = None
) -> Events:
    """Every event of one stream, parsed by ``parser``."""
    headers = {} if request_id is None else {"x-request-id": request_id}
    if parser == "sse-httpx-sse":
        with connect_sse(http, "POST", STREAM, json=body, headers=headers) as source:
            assert source.response.status_code == 200
            return [(event.event, event.json()) for event in source.iter_sse()]
    accept, lines = (NDJSON, ndjson_lines) if parser == "ndjson-lines" else (SSE, sse_lines)
    headers["accept"] = accept
    with http.stream("POST", STREAM, json=body, headers=headers) as response:
        assert response.status_code == 200, response.read()
        return list(lines(response))


def order(events: Events) -> str:
    return "".join(LETTER[name] for name, _ in events)


def command_rows(events: Events) -> np.ndarray:
    rows = [(d["t"], d["linear"]["x"], d["angular"]["z"]) for n, d in events if n == "command"]
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def assert_path_event(path: PlanResult, reference: PlanResult) -> None:
    """The path event is the plain plan's result, its commands left to the events."""
    assert path.status is reference.status
    assert path.path == reference.path and path.cost == reference.cost
    assert path.expanded == reference.expanded
    assert path.commands is not None and reference.commands is not None
    assert len(path.commands.commands) == 0
    assert np.array_equal(path.commands.trajectory_array, reference.commands.trajectory_array)
    for name in ("rate_hz", "outcome", "duration_s", "length_m"):
        assert getattr(path.commands, name) == getattr(reference.commands, name), name


# ---------------------------------------------------------------- order


@pytest.mark.parametrize("parser", ["ndjson-lines", "sse-httpx-sse", "sse-lines"])
def test_events_come_in_order_with_the_plans_commands(
    http: httpx.Client, costly_plan: dict[str, Any], reference: PlanResult, parser: str
) -> None:
    events = read(http, costly_plan, parser)
    assert ORDER.fullmatch(order(events)), order(events)[:80]
    accepted = Accepted.model_validate(events[0][1])
    assert accepted.planner == "dijkstra" and accepted.request_id

    progress = [Progress.model_validate(d) for n, d in events if n == "progress"]
    assert progress, "a 2.25 M-cell search reports its progress"
    assert all(p.request_id == accepted.request_id for p in progress)
    assert [p.expanded for p in progress] == sorted(p.expanded for p in progress)
    gaps = np.diff([p.elapsed_ms for p in progress])
    assert (gaps >= 99.9).all(), gaps  # at most every 100 ms

    (path,) = [PlanResult.model_validate(d) for n, d in events if n == "path"]
    assert_path_event(path, reference)
    assert path.request_id == accepted.request_id

    # One command event per control tick: the plain plan's commands, the same numbers.
    assert np.array_equal(command_rows(events), reference.commands.commands_array)
    done = StreamDone.model_validate(events[-1][1])
    assert done.status == "SUCCEEDED" and done.request_id == accepted.request_id
    assert done.commands_sent == len(reference.commands.commands)


def test_a_plan_without_commands_streams_accepted_path_done(http: httpx.Client) -> None:
    body = room_plan(request_id="no-commands")
    events = read(http, body, "ndjson-lines")
    assert re.fullmatch(r"AP*LD", order(events)), order(events)
    path = PlanResult.model_validate(events[-2][1])
    assert path.status is PlanStatus.SUCCEEDED and path.commands is None
    assert (
        path.path == PlanResult.model_validate_json(http.post("/v1/plan", json=body).content).path
    )
    done = StreamDone.model_validate(events[-1][1])
    assert (done.status, done.commands_sent, done.request_id) == ("SUCCEEDED", 0, "no-commands")


# --------------------------------------------------------------- pacing


def test_realtime_commands_keep_the_control_rate_without_holding_a_worker(
    http: httpx.Client,
) -> None:
    rate = 20.0
    body = room_plan(commands={**COMMANDS, "rate_hz": rate, "realtime": True})
    arrivals: list[float] = []
    with http.stream("POST", STREAM, json=body, headers={"accept": NDJSON}) as response:
        events = ndjson_lines(response)  # held: closing it would close the connection
        for name, _ in events:
            if name == "command":
                arrivals.append(time.monotonic())
            if len(arrivals) == 25:
                break
        # Pacing holds no plan worker: the plan is over, the stream is still open.
        assert status(http) == (0, 1)
    # The client went away mid-stream: the stream closes and the worker serves again.
    assert wait_for(lambda: status(http) == (0, 0), 2.0) is not None
    assert http.post("/v1/plan", json=room_plan()).json()["status"] == "SUCCEEDED"
    period = statistics.median(np.diff(arrivals))
    assert abs(period - 1.0 / rate) <= 0.1 / rate, period


def test_a_realtime_stream_keeps_to_its_schedule_to_the_end(http: httpx.Client) -> None:
    """Each command waits for its own time from the first, so lateness never adds up:
    the last command comes (n - 1) / rate after the first, give or take one delay."""
    rate = 50.0
    body = room_plan(
        goal={"x": 1.5, "y": 1.0}, commands={**COMMANDS, "rate_hz": rate, "realtime": True}
    )
    events = read(http, body, "ndjson-lines")
    assert ORDER.fullmatch(order(events))
    done = StreamDone.model_validate(events[-1][1])
    expected = (done.commands_sent - 1) / rate
    assert done.commands_sent > 20 and abs(done.duration_s - expected) < 0.25, (done, expected)


# ----------------------------------------------------------- disconnect


def test_disconnect_during_a_long_search_cancels_it_and_frees_the_worker(
    http: httpx.Client,
) -> None:
    size = 3000
    body = {
        "map": random_costmap(size, seed=11),
        "start": {"cell": [0, 0]},
        "goal": {"cell": [size - 1, size - 1]},
        "planner": "dijkstra",
        "cost_scale": 10.0,
        "deadline_ms": 60_000,
    }
    progress: list[Progress] = []
    with http.stream("POST", STREAM, json=body, headers={"accept": NDJSON}) as response:
        assert response.status_code == 200
        events = ndjson_lines(response)  # held: closing it would close the connection
        for name, data in events:
            if name == "progress":
                progress.append(Progress.model_validate(data))
            if len(progress) == 2:
                break
        assert status(http) == (1, 1)
        # The one worker is taken: another stream is refused before it starts.
        busy = http.post(STREAM, json=room_plan(), headers={"accept": NDJSON})
        assert error_of(busy, 503, "BUSY") and busy.headers["retry-after"]
    freed_s = wait_for(lambda: status(http)[0] == 0, 2.0)
    assert freed_s is not None, "the search kept its worker after the client left"
    # The search was cut short: at the rate it was going it had far longer to run.
    first, last = progress
    rate = (last.expanded - first.expanded) / ((last.elapsed_ms - first.elapsed_ms) / 1000.0)
    remaining_s = (size * size - last.expanded) / rate
    assert freed_s < remaining_s / 3, (freed_s, remaining_s)
    assert http.post("/v1/plan", json=room_plan()).json()["status"] == "SUCCEEDED"


def logged(caplog: pytest.LogCaptureFixture, rid: str) -> dict[str, Any]:
    """The one log line of request ``rid`` (written when the stream has ended)."""
    lines: list[logging.LogRecord] = []

    def written() -> bool:
        lines[:] = [
            r for r in caplog.records if getattr(r, "wayplan_fields", {}).get("request_id") == rid
        ]
        return bool(lines)

    assert wait_for(written, 2.0) is not None
    assert len(lines) == 1
    return lines[0].wayplan_fields


def test_a_stream_logs_one_line_when_it_ends(
    http: httpx.Client, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.INFO, logger="wayplan.http"):
        events = read(http, room_plan(commands=COMMANDS), "ndjson-lines", request_id="whole")
        whole = logged(caplog, "whole")
        realtime = room_plan(commands={**COMMANDS, "realtime": True})
        headers = {"accept": NDJSON, "x-request-id": "cut"}
        with http.stream("POST", STREAM, json=realtime, headers=headers) as response:
            names = (name for name, _ in ndjson_lines(response) if name != "progress")
            assert [next(names) for _ in range(3)] == ["accepted", "path", "command"]
        cut = logged(caplog, "cut")
    assert whole["path"] == STREAM and whole["http_status"] == 200
    assert whole["planner"] == "astar" and whole["status"] == "SUCCEEDED"
    assert whole["commands_sent"] == order(events).count("C") > 0 and "stream" not in whole
    assert whole["planning_time_ms"] >= 0
    # Closed by the client after its first command: the plan's status, a short count.
    assert cut["status"] == "SUCCEEDED" and cut["stream"] == "CLOSED_EARLY"
    assert 1 <= cut["commands_sent"] < whole["commands_sent"]


# ------------------------------------------------------------ negotiation


@pytest.mark.parametrize(
    ("accept", "media"),
    [
        (SSE, SSE),
        (NDJSON, NDJSON),
        ("text/*", SSE),
        (f"{NDJSON}, {SSE};q=0.5", NDJSON),
        (f"{NDJSON};q=0.4, {SSE};q=0.5", SSE),
        (f"*/*, {NDJSON}", NDJSON),
        (f"{SSE}, {NDJSON}", SSE),  # a tie: Server-Sent Events
    ],
)
def test_accept_picks_the_format(accept: str, media: str) -> None:
    assert stream_format(accept) == media


@pytest.mark.parametrize(
    "accept", [None, "", "*/*", "application/json", "text/html", f"{SSE};q=0", "image/*"]
)
def test_accept_naming_neither_format_is_406(accept: str | None, http: httpx.Client) -> None:
    with pytest.raises(NotAcceptable):
        stream_format(accept)
    headers = {} if accept is None else {"accept": accept}
    reply = http.post(STREAM, json=room_plan(), headers=headers)
    error = error_of(reply, 406, "INVALID_REQUEST")
    assert SSE in error["message"] and NDJSON in error["message"]
    assert error["details"][0]["loc"] == ["header", "Accept"]


# --------------------------------------------------------------- errors


@pytest.mark.parametrize(
    ("body", "headers", "http_status", "code"),
    [
        (b'{"map": {"kind": "builtin", "name": "demo"}}', {}, 422, "INVALID_REQUEST"),
        (b"{not json", {}, 422, "INVALID_REQUEST"),
        (json.dumps(room_plan(planner="teleport")).encode(), {}, 404, "INVALID_PLANNER"),
        (json.dumps(room_plan(options={"epsilon": -1})).encode(), {}, 422, "INVALID_REQUEST"),
        (json.dumps(room_plan()).encode(), {"content-type": "text/plain"}, 415, "INVALID_REQUEST"),
    ],
    ids=["missing-fields", "not-json", "unknown-planner", "bad-options", "not-json-media"],
)
def test_a_request_that_cannot_start_is_a_plain_error(
    http: httpx.Client, body: bytes, headers: dict[str, str], http_status: int, code: str
) -> None:
    """Decoding, the planner and its options are checked before ``accepted``: a request
    that fails them gets the same error reply as /v1/plan, no stream."""
    sent = {"content-type": "application/json", "accept": NDJSON, **headers}
    error_of(http.post(STREAM, content=body, headers=sent), http_status, code)


def test_an_error_after_accepted_is_the_last_event(http: httpx.Client) -> None:
    body = room_plan(map={"kind": "builtin", "name": "atlantis"})
    for parser in ("ndjson-lines", "sse-httpx-sse"):
        events = read(http, body, parser)
        assert order(events) == "AE", order(events)
        error = events[-1][1]["error"]
        assert error["code"] == "MAP_NOT_FOUND" and "demo" in error["details"][0]["valid"]


def test_a_failed_plan_is_a_status_in_path_and_done(http: httpx.Client) -> None:
    blocked = np.zeros((60, 80), dtype=np.int8)
    blocked[10, 10] = 100
    body = room_plan(map=grid_spec(blocked), start={"cell": [10, 10]}, commands=COMMANDS)
    events = read(http, body, "ndjson-lines")
    assert order(events) == "ALD"
    assert PlanResult.model_validate(events[1][1]).status is PlanStatus.START_OCCUPIED
    done = StreamDone.model_validate(events[2][1])
    assert (done.status, done.commands_sent) == ("START_OCCUPIED", 0)


def test_commands_that_would_not_arrive_are_not_sent(http: httpx.Client) -> None:
    """GOAL_NOT_REACHED (and COLLISION_PREDICTED): the path event says what the
    follower would do, and no command is sent to drive it."""
    body = room_plan(commands={**COMMANDS, "max_duration_s": 0.5})
    events = read(http, body, "ndjson-lines")
    assert re.fullmatch(r"AP*LD", order(events)), order(events)
    path = PlanResult.model_validate(events[-2][1])
    assert path.status is PlanStatus.GOAL_NOT_REACHED
    assert path.commands is not None and path.commands.outcome == "OUT_OF_TIME"
    assert len(path.commands.trajectory) > 1
    done = StreamDone.model_validate(events[-1][1])
    assert (done.status, done.commands_sent) == ("GOAL_NOT_REACHED", 0)


def test_status_counts_the_work_in_flight(http: httpx.Client, server: BackgroundServer) -> None:
    reply = http.get("/v1/status")
    assert reply.status_code == 200
    settings = server.app.state.settings
    assert reply.json() == {
        "plans_in_flight": 0,
        "plan_capacity": settings.workers + settings.queue_length,
        "steps_in_flight": 0,
        "streams_open": 0,
    }


def test_the_stream_is_in_the_openapi_document(http: httpx.Client) -> None:
    doc = http.get("/openapi.json").json()
    operation = doc["paths"][STREAM]["post"]
    assert operation["requestBody"]["content"]["application/json"]["schema"] == {
        "$ref": "#/components/schemas/PlanRequest"
    }
    assert {SSE, NDJSON} <= set(operation["responses"]["200"]["content"])
    for code in ("404", "406", "413", "415", "422", "503"):
        schema = operation["responses"][code]["content"]["application/json"]["schema"]
        assert schema == {"$ref": "#/components/schemas/ErrorReply"}
    assert {"Accepted", "Progress", "TimedTwist", "StreamDone"} <= set(doc["components"]["schemas"])
    assert doc["paths"]["/v1/status"]["get"]["responses"]["200"]
