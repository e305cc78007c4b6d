"""The step API over a real HTTP server and real Zenoh sessions on 127.0.0.1: the same
result as the engine, state carried by the client, errors as documented, the avoider
catalogue, the robot step channel, and steps answered while every plan worker is busy."""

from __future__ import annotations

import contextlib
import http.client
import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
import zenoh
from reference.scans import empty, wall_ahead

from wayplan.models import AvoiderInfo, StepRequest, StepResult
from wayplan.transports import codec

from .zenoh_harness import (
    REPO_ROOT,
    InProcessReplica,
    big_plan,
    free_port,
    replica_settings,
    replies,
    result_of,
    session_seeing,
)

STEP: dict[str, Any] = {
    "pose": {"x": 0.0, "y": 0.0, "yaw": 0.0},
    "goal": {"x": 3.0, "y": 1.0},
    "scan": wall_ahead(0.7),
    "robot": {"radius": 0.15},
    "velocity": {"linear": 0.2, "angular": 0.0},
}
TIMING = ("step_time_ms", "state")


def comparable(result: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in result.items() if k not in TIMING}


# ------------------------------------------------------------------ HTTP


def test_http_step_equals_the_engine_and_carries_state(client: httpx.Client, http_engine) -> None:
    reply = client.post("/v1/step", json=STEP)
    assert reply.status_code == 200, reply.text
    body = reply.json()
    StepResult.model_validate(body)
    assert comparable(body) == comparable(
        http_engine.step(codec.decode(StepRequest, STEP)).model_dump(mode="json")
    )
    second = client.post("/v1/step", json={**STEP, "state": body["state"]})
    assert second.status_code == 200, second.text


def test_http_avoider_catalogue_lists_the_registry(client: httpx.Client, http_engine) -> None:
    reply = client.get("/v1/avoiders")
    assert reply.status_code == 200
    infos = [AvoiderInfo.model_validate(item) for item in reply.json()]
    assert [i.name for i in infos] == [i.name for i in http_engine.avoiders()]
    assert "potential_field" in [i.name for i in infos]
    pf = next(i for i in infos if i.name == "potential_field")
    assert "influence_radius" in pf.options_schema["properties"]


@pytest.mark.parametrize(
    ("change", "status", "code"),
    [
        ({"state": "v1.e30.forged"}, 422, "INVALID_STATE"),
        ({"avoider": "teleport"}, 404, "INVALID_AVOIDER"),
        ({"scan": {**empty(), "angle_increment": 0}}, 422, "INVALID_REQUEST"),
        ({"scan": {**empty(), "ranges": [1.0] * 12}}, 422, "INVALID_REQUEST"),
        ({"scan": {**empty(), "ranges": [-1.0] * 360}}, 422, "INVALID_REQUEST"),
        ({"scan": {**empty(), "ranges": ["far"] * 360}}, 422, "INVALID_REQUEST"),
        ({"robot": {"max_linear_speed": 0}}, 422, "INVALID_REQUEST"),
        ({"robot": {"max_angular_accel": -2}}, 422, "INVALID_REQUEST"),
    ],
)
def test_http_step_errors(client: httpx.Client, change: dict, status: int, code: str) -> None:
    reply = client.post("/v1/step", json={**STEP, **change})
    assert reply.status_code == status, reply.text
    error = reply.json()["error"]
    assert error["code"] == code
    assert error["message"] and len(error["message"]) < 400


def test_a_state_from_another_avoider_token_is_refused(client: httpx.Client) -> None:
    token = client.post("/v1/step", json=STEP).json()["state"]
    _, body, mac = token.split(".")
    assert client.post("/v1/step", json={**STEP, "state": f"v9.{body}.{mac}"}).status_code == 422


# Plan clients live in their own processes, as a real service's clients do; each posts
# a 1500x1500 Dijkstra plan (a 3 MB body) again as soon as the last one is answered.
_PLAN_LOADER = """
import http.client, sys
host, port, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
body = open(path, "rb").read()
connection = http.client.HTTPConnection(host, port, timeout=120)
while True:
    connection.request("POST", "/v1/plan", body=body, headers={"Content-Type": "application/json"})
    reply = connection.getresponse()
    reply.read()
    print(reply.status, flush=True)
"""
STEP_WINDOWS = 8  # at most this many measurement windows; one must meet the limit
STEPS_PER_WINDOW = 250
STEP_PERIOD_S = 0.01  # 100 Hz, five to ten times a real control loop's rate
STEP_P99_MS = 20.0  # issue 9


def _post(connection: http.client.HTTPConnection, path: str, body: bytes) -> tuple[int, bytes]:
    connection.request("POST", path, body=body, headers={"Content-Type": "application/json"})
    reply = connection.getresponse()
    return reply.status, reply.read()


@contextlib.contextmanager
def _service_process(port: int, **env: str) -> Iterator[str]:
    """``wayplan serve`` (HTTP only) in a child process on 127.0.0.1:``port``, ready."""
    environment = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO_ROOT / "service"), str(REPO_ROOT / "clients")]),
        **env,
    }
    child = subprocess.Popen(
        [sys.executable, "-m", "wayplan", "serve", "--port", str(port), "--no-zenoh"],
        env=environment,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=REPO_ROOT,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            assert child.poll() is None, "the service exited"
            assert time.monotonic() < deadline, "the service never became ready"
            try:
                if httpx.get(f"{url}/readyz", timeout=2.0).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        yield url
    finally:
        child.terminate()
        try:
            child.wait(timeout=15)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait(timeout=10)


def test_steps_answer_promptly_while_every_plan_worker_is_busy(tmp_path) -> None:
    """Every plan worker busy with long plans and the plan queue full; steps keep their
    own lane and answer within 20 ms p99.

    The service runs in its own process, as in production; as many plan clients as the
    plan lane admits (workers + queue) keep it full from their own processes, and the
    steps come from this one. The machine may be loaded by others, so the steps are
    timed in windows of 250, up to 8, until one window's p99 meets the limit: a burst
    of load from elsewhere spoils a window, a slow step lane spoils them all (plan
    decoding that held the GIL for tens of milliseconds failed every window)."""
    workers, queue_length = 2, 2
    plan_body = tmp_path / "plan.json"
    plan_body.write_text(json.dumps(big_plan("dijkstra", size=1500)))
    step_body = json.dumps(STEP).encode()
    windows: list[list[float]] = []
    port = free_port()
    service = _service_process(
        port,
        WAYPLAN_WORKERS=str(workers),
        WAYPLAN_QUEUE_LENGTH=str(queue_length),
        WAYPLAN_MAX_CELLS="4000000",
        WAYPLAN_STEP_WORKERS="1",
    )
    with service as url:
        host = "127.0.0.1"
        loaders = [
            subprocess.Popen(
                [sys.executable, "-c", _PLAN_LOADER, host, str(port), str(plan_body)],
                stdout=subprocess.PIPE,
                text=True,
            )
            for _ in range(workers + queue_length)
        ]
        try:
            with httpx.Client(base_url=url, timeout=120) as probe:
                deadline = time.monotonic() + 60
                while time.monotonic() < deadline:  # the lane is full once a plan is refused
                    refused = probe.post("/v1/plan", content=plan_body.read_bytes())
                    if refused.status_code == 503:
                        break
                else:
                    pytest.fail("the plan lane never filled up")
            # A fresh keep-alive connection (an idle one is closed after 5 s), warmed up.
            stepper = http.client.HTTPConnection(host, port, timeout=60)
            for _ in range(50):
                assert _post(stepper, "/v1/step", step_body)[0] == 200
            for _ in range(STEP_WINDOWS):
                latencies = []
                for _ in range(STEPS_PER_WINDOW):
                    began = time.perf_counter()
                    status, reply = _post(stepper, "/v1/step", step_body)
                    latencies.append((time.perf_counter() - began) * 1000)
                    assert status == 200, reply[:300]
                    time.sleep(STEP_PERIOD_S)
                windows.append(latencies)
                if np.percentile(latencies, 99) <= STEP_P99_MS:
                    break
        finally:
            for loader in loaders:
                loader.kill()
            answered = [loader.communicate(timeout=30)[0].split() for loader in loaders]
    # Plans really ran while the steps did; a plan that found the lane full was refused.
    statuses = [status for out in answered for status in out]
    assert set(statuses) <= {"200", "503"}, set(statuses)
    assert statuses.count("200") >= 4 * workers, statuses
    p99s = [round(float(np.percentile(w, 99)), 1) for w in windows]
    assert min(p99s) <= STEP_P99_MS, f"step p99 {p99s} ms (per window) under plan load"


# ----------------------------------------------------------------- Zenoh


@pytest.fixture(scope="module")
def replica() -> Iterator[InProcessReplica]:
    settings = replica_settings("stepper", state_key="zenoh-step-key-0123456789")
    with InProcessReplica(settings) as running:
        yield running


@pytest.fixture(scope="module")
def session(replica: InProcessReplica) -> Iterator[zenoh.Session]:
    with session_seeing(replica) as plain:
        yield plain


def test_zenoh_step_query_equals_the_engine(session, replica: InProcessReplica) -> None:
    for key in ("wayplan/step", "wayplan/replica/stepper/step"):
        body = result_of(replies(session, key, STEP))
        expected = replica.engine.step(codec.decode(StepRequest, STEP)).model_dump(mode="json")
        assert comparable(body) == comparable(expected)
        # the token is good for the next step on the same key
        follow = result_of(replies(session, key, {**STEP, "state": body["state"]}))
        assert follow["status"] == "RUNNING"


def test_zenoh_avoiders_and_errors(session) -> None:
    infos = result_of(replies(session, "wayplan/avoiders"))
    assert "potential_field" in [i["name"] for i in infos]
    items = replies(session, "wayplan/step", {**STEP, "state": "v1.e30.forged"})
    assert len(items) == 1 and not items[0]["ok"]
    assert json.loads(items[0]["body"])["error"]["code"] == "INVALID_STATE"


def test_robot_step_channel_publishes_cmd_vel_and_status(session) -> None:
    commands: list[dict] = []
    statuses: list[dict] = []
    got = threading.Event()

    # One subscriber for the robot's keys: zenoh-python calls each subscriber from its
    # own thread, so only one subscriber sees cmd_vel and the status in the order they
    # were published (docs/zenoh.md tells robots the same).
    def on_robot(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if key.endswith("/cmd_vel"):
            commands.append(json.loads(sample.payload.to_bytes()))
        elif key.endswith("/step/status"):
            statuses.append(json.loads(sample.payload.to_bytes()))
            got.set()

    subs = [session.declare_subscriber("wayplan/robot/rs1/**", on_robot)]
    try:
        # Until the subscriptions have reached the replica a publication may go unseen:
        # send the step again (bounded) until its status arrives.
        for _ in range(20):
            session.put("wayplan/robot/rs1/step/request", json.dumps(STEP))
            if got.wait(0.5):
                break
        assert got.is_set(), "no step status"
        assert statuses[0]["status"] == "RUNNING"
        assert commands and commands[-1] == statuses[0]["command"]

        got.clear()
        session.put("wayplan/robot/rs1/step/request", json.dumps({**STEP, "dt": -1}))
        assert got.wait(10.0), "no error status"
        assert statuses[-1]["error"]["code"] == "INVALID_REQUEST"
        deadline = time.monotonic() + 5
        while len(commands) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        zero = {"linear": {"x": 0.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}
        assert commands[-1] == zero  # a failed step stops the robot
    finally:
        for sub in subs:
            sub.undeclare()
