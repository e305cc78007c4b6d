"""Real Zenoh sessions for the tests, on 127.0.0.1 only.

Every session listens and connects on explicit ``tcp/127.0.0.1:<free port>``
endpoints with multicast scouting off, so tests never see another test's (or the
host's) Zenoh traffic. Replicas run in-process (:class:`InProcessReplica`) or as
``python -m wayplan serve --no-http`` processes (:class:`ReplicaProcess`); every
waiting is on an event with a timeout.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import zenoh

from wayplan.engine import Engine
from wayplan.models import PlanResult
from wayplan.settings import WayplanSettings
from wayplan.transports.zenoh import ZenohTransport
from wayplan.transports.zenoh.config import config_from
from wayplan.transports.zenoh.protocol import Keys, RobotStatus, parse_attachment
from wayplan.workers import WorkerPool

REPO_ROOT = Path(__file__).resolve().parents[2]
NAMESPACE = "wayplan"


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def endpoint(port: int | None = None) -> str:
    return f"tcp/127.0.0.1:{port if port is not None else free_port()}"


def peer_config(listen: Iterable[str] = (), connect: Iterable[str] = ()) -> zenoh.Config:
    return config_from(
        {
            "mode": "peer",
            "listen/endpoints": list(listen),
            "connect/endpoints": list(connect),
            "scouting/multicast/enabled": False,
        }
    )


def open_peer(listen: Iterable[str] = (), connect: Iterable[str] = ()) -> zenoh.Session:
    return zenoh.open(peer_config(listen, connect))


class LivelinessWatch:
    """The live replica ids seen by ``session``, with a condition to wait on."""

    def __init__(self, session: zenoh.Session, namespace: str = NAMESPACE) -> None:
        self.keys = Keys(namespace)
        self.alive: set[str] = set()
        self.gone: list[str] = []
        self._changed = threading.Condition()
        self._sub = session.liveliness().declare_subscriber(
            self.keys.alive_any, self._on_sample, history=True
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        replica = self.keys.replica_of_alive(str(sample.key_expr))
        if replica is None:
            return
        with self._changed:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(replica)
            else:
                self.alive.discard(replica)
                self.gone.append(replica)
            self._changed.notify_all()

    def wait(self, predicate: Callable[[set[str]], bool], timeout_s: float) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: predicate(self.alive), timeout_s)

    def close(self) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._sub.undeclare()


@contextlib.contextmanager
def session_seeing(replica: InProcessReplica) -> Iterator[zenoh.Session]:
    """A plain peer session connected to ``replica``, once its liveliness token is seen."""
    plain = open_peer(connect=[replica.endpoint])
    watch = LivelinessWatch(plain)
    try:
        replica_id = replica.settings.replica_id
        assert watch.wait(lambda alive: replica_id in alive, 10.0), "replica token never seen"
    finally:
        watch.close()
    try:
        yield plain
    finally:
        plain.close()


def replica_settings(
    replica_id: str, connect: Iterable[str] = (), **overrides: Any
) -> WayplanSettings:
    values: dict[str, Any] = {
        "zenoh_listen": [endpoint()],
        "zenoh_connect": list(connect),
        "replica_id": replica_id,
        "workers": 2,
        "queue_length": 16,
        "shutdown_grace_s": 2.0,
        **overrides,
    }
    return WayplanSettings(**values)


class GatedEngine(Engine):
    """Holds every plan at a gate (bounded) so the test controls when workers free up."""

    def __init__(self, settings: WayplanSettings) -> None:
        super().__init__(settings)
        self.gate = threading.Event()
        self.started = threading.Event()

    def plan(self, request, **kwargs):
        self.started.set()
        self.gate.wait(20.0)
        return super().plan(request, **kwargs)


class InProcessReplica:
    """A ZenohTransport with its own engine and pool, in this process."""

    def __init__(
        self,
        settings: WayplanSettings,
        *,
        engine: Engine | None = None,
        pool: WorkerPool | None = None,
    ) -> None:
        self.settings = settings
        self.engine = engine or Engine(settings)
        self._own_pool = pool is None
        self.pool = pool or WorkerPool.for_plans(settings)
        self.transport = ZenohTransport(settings, self.engine, self.pool)
        self.endpoint = settings.zenoh_listen[0]

    def __enter__(self) -> InProcessReplica:
        self.transport.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.transport.close(grace_s=2.0)
        if self._own_pool:
            self.pool.shutdown(wait=True)


class ReplicaProcess:
    """``python -m wayplan serve --no-http`` as a child process; stopped in ``stop()``."""

    def __init__(self, replica_id: str, connect: Iterable[str], log_dir: Path, **env: str) -> None:
        self.replica_id = replica_id
        self.endpoint = endpoint()
        self.log_path = log_dir / f"replica-{replica_id}.log"
        environment = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join([str(REPO_ROOT / "service"), str(REPO_ROOT / "clients")]),
            "WAYPLAN_ZENOH_LISTEN": self.endpoint,
            "WAYPLAN_ZENOH_CONNECT": ",".join(connect),
            "WAYPLAN_REPLICA_ID": replica_id,
            "WAYPLAN_WORKERS": "2",
            "WAYPLAN_SHUTDOWN_GRACE_S": "2",
            "WAYPLAN_LOG_LEVEL": "INFO",
            **env,
        }
        self._log = self.log_path.open("wb")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "wayplan", "serve", "--no-http"],
            env=environment,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            cwd=REPO_ROOT,
        )

    @property
    def pid(self) -> int:
        return self.process.pid

    def log_text(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def kill(self) -> None:
        """SIGKILL this child (by its own pid) and reap it."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGKILL)
        self.process.wait(timeout=10)

    def terminate(self, timeout_s: float = 10.0) -> int:
        """SIGTERM, wait for the exit code; SIGKILL if it does not exit in time."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise

    def stop(self) -> None:
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.terminate()
        self._log.close()


# ------------------------------------------------------------ plain queries

NONE = zenoh.ConsolidationMode.NONE
DEMO = {"kind": "builtin", "name": "demo"}
DEMO_PLAN = {"map": DEMO, "start": {"cell": [5, 5]}, "goal": {"cell": [130, 60]}}


def open_grid(size: int) -> dict[str, Any]:
    data = base64.b64encode(bytes(size * size)).decode()
    return {
        "kind": "occupancy_grid",
        "width": size,
        "height": size,
        "resolution": 0.05,
        "encoding": "base64",
        "data": data,
    }


def big_plan(planner: str = "dijkstra", size: int = 2000, **extra: Any) -> dict[str, Any]:
    return {
        "map": open_grid(size),
        "start": {"cell": [0, 0]},
        "goal": {"cell": [size - 1, size - 1]},
        "planner": planner,
        **extra,
    }


def replies(
    session: zenoh.Session,
    key: str,
    payload: Any = None,
    *,
    consolidation: zenoh.ConsolidationMode | None = NONE,
    timeout: float = 20.0,
    **kwargs: Any,
) -> list[dict[str, Any]]:
    """Every reply of one get, in arrival order, as plain dicts."""
    options = {"consolidation": consolidation} if consolidation is not None else {}
    if payload is not None and not isinstance(payload, bytes | str):
        payload = json.dumps(payload)
    out = []
    for reply in session.get(key, payload=payload, timeout=timeout, **options, **kwargs):
        if reply.ok is not None:
            sample = reply.ok
            fields = parse_attachment(sample.attachment.to_bytes() if sample.attachment else None)
            out.append(
                {
                    "ok": True,
                    "kind": fields.get("kind"),
                    "replica": fields.get("replica"),
                    "encoding": str(sample.encoding),
                    "body": sample.payload.to_bytes(),
                    "key": str(sample.key_expr),
                    "at": time.monotonic(),
                }
            )
        else:
            out.append(
                {
                    "ok": False,
                    "body": reply.err.payload.to_bytes(),
                    "encoding": str(reply.err.encoding),
                    "at": time.monotonic(),
                }
            )
    return out


def result_of(items: list[dict[str, Any]]) -> dict[str, Any]:
    assert items and items[-1]["ok"], items
    assert items[-1]["kind"] == "result"
    return json.loads(items[-1]["body"])


def start_stream(
    plain: zenoh.Session, key: str, body: dict[str, Any]
) -> tuple[list[tuple[str, bytes]], threading.Event, threading.Event]:
    got: list[tuple[str, bytes]] = []
    accepted, done = threading.Event(), threading.Event()

    def on_reply(reply: zenoh.Reply) -> None:
        if reply.ok is not None:
            kind = parse_attachment(reply.ok.attachment.to_bytes()).get("kind", "")
            got.append((kind, reply.ok.payload.to_bytes()))
            if kind == "accepted":
                accepted.set()
        else:
            got.append(("error", reply.err.payload.to_bytes()))

    plain.get(
        key,
        zenoh.handlers.Callback(on_reply, done.set),
        payload=json.dumps(body),
        consolidation=NONE,
        timeout=30.0,
    )
    return got, accepted, done


class Mailbox:
    """Samples on one robot's path and status keys, with a condition to wait on."""

    def __init__(self, session: zenoh.Session, robot: str) -> None:
        self.path: list[PlanResult] = []
        self.status: list[RobotStatus] = []
        self._changed = threading.Condition()
        self._subs = [
            session.declare_subscriber(f"wayplan/robot/{robot}/path", self._on_path),
            session.declare_subscriber(f"wayplan/robot/{robot}/status", self._on_status),
        ]

    def _on_path(self, sample: zenoh.Sample) -> None:
        with self._changed:
            self.path.append(PlanResult.model_validate_json(sample.payload.to_bytes()))
            self._changed.notify_all()

    def _on_status(self, sample: zenoh.Sample) -> None:
        with self._changed:
            self.status.append(RobotStatus.model_validate_json(sample.payload.to_bytes()))
            self._changed.notify_all()

    def wait_final(self, request_id: str | None, timeout_s: float = 15.0) -> list[RobotStatus]:
        def final() -> list[RobotStatus]:
            return [s for s in self.status if s.request_id == request_id and s.status != "ACCEPTED"]

        with self._changed:
            self._changed.wait_for(lambda: bool(final()), timeout_s)
            return [s for s in self.status if s.request_id == request_id]

    def wait_path(self, request_id: str, timeout_s: float = 15.0) -> list[PlanResult]:
        """The paths published so far, once one for ``request_id`` is among them."""
        with self._changed:
            self._changed.wait_for(
                lambda: any(p.request_id == request_id for p in self.path), timeout_s
            )
            return list(self.path)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


class RobotTape:
    """Everything published under ``wayplan/robot/<robot>/*`` (path, status, cmd_vel),
    in arrival order, from ONE subscriber: zenoh-python runs each subscriber's
    callbacks on a thread of its own, so only one subscriber sees the order sent."""

    def __init__(self, session: zenoh.Session, robot: str) -> None:
        self.robot = robot
        self.items: list[dict[str, Any]] = []
        self._changed = threading.Condition()
        self._sub = session.declare_subscriber(f"wayplan/robot/{robot}/*", self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        suffix = str(sample.key_expr).rsplit("/", 1)[1]
        if suffix not in ("path", "status", "cmd_vel"):
            return
        fields = parse_attachment(sample.attachment.to_bytes() if sample.attachment else None)
        body = json.loads(sample.payload.to_bytes())
        with self._changed:
            self.items.append(
                {"key": suffix, "fields": fields, "body": body, "at": time.monotonic()}
            )
            self._changed.notify_all()

    def wait(self, predicate: Callable[[list[dict[str, Any]]], bool], timeout_s: float) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: predicate(self.items), timeout_s)

    def wait_final(self, request_id: str, timeout_s: float = 20.0) -> dict[str, Any]:
        """The body of ``request_id``'s final status (AssertionError if none in time)."""
        if not self.wait(lambda items: self.final(request_id) is not None, timeout_s):
            raise AssertionError(f"no final status for {request_id}: {self.summary()}")
        final = self.final(request_id)
        assert final is not None
        return final

    def final(self, request_id: str) -> dict[str, Any] | None:
        for item in self.snapshot():
            body = item["body"]
            if item["key"] != "status" or body["request_id"] != request_id:
                continue
            if body["status"] != "ACCEPTED":
                return body
        return None

    def commands(self, request_id: str) -> list[dict[str, Any]]:
        """The cmd_vel items of ``request_id`` (seq None: the zero Twist of a stop)."""
        return [
            item
            for item in self.snapshot()
            if item["key"] == "cmd_vel" and item["fields"].get("request_id") == request_id
        ]

    def of(self, request_id: str) -> list[dict[str, Any]]:
        """Every item of ``request_id``, in order."""
        out = []
        for item in self.snapshot():
            rid = item["fields"].get("request_id") if item["key"] == "cmd_vel" else None
            if item["key"] != "cmd_vel":
                rid = item["body"].get("request_id")
            if rid == request_id:
                out.append(item)
        return out

    def snapshot(self) -> list[dict[str, Any]]:
        with self._changed:
            return list(self.items)

    def summary(self) -> list[str]:
        return [
            f"{i['key']}:{i['body'].get('status', i['fields'].get('seq', ''))}"
            for i in self.snapshot()[-12:]
        ]

    def close(self) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._sub.undeclare()
