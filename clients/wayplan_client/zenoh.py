"""Zenoh client: the same calls as the HTTP clients, plus ``plan_stream``, spread over
replicas, and a robot's command stream (``drive``, ``drive_async``, ``stop``).

The client watches the replicas' liveliness tokens (``<ns>/alive/<id>``), sends each
query to the next live replica in turn (``<ns>/replica/<id>/<service>``), and retries
on another replica when the one it asked dies, leaves, times out or is BUSY. The
service is stateless, so a retried request is simply answered again. Every ``get``
uses ``ConsolidationMode.NONE``, without which Zenoh would hold back all but the last
reply of a plan stream.
"""

from __future__ import annotations

import json
import logging
from collections import Counter
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

import zenoh
from pydantic import BaseModel, TypeAdapter

from wayplan.models import (
    AvoiderInfo,
    PlannerInfo,
    PlanRequest,
    PlanResult,
    StepRequest,
    StepResult,
    ValidatePathRequest,
    ValidatePathResult,
)
from wayplan.transports.zenoh.protocol import (
    KIND_ACCEPTED,
    KIND_PROGRESS,
    KIND_RESULT,
    Accepted,
    Keys,
    Progress,
    parse_attachment,
)
from wayplan.transports.zenoh.replicas import LiveReplicas
from wayplan_client import _requests
from wayplan_client.errors import PROTOCOL, TIMEOUT, UNAVAILABLE, WayplanError
from wayplan_client.zenoh_drive import AsyncRobotDrive, Rerequest, RobotDrive

if TYPE_CHECKING:
    from wayplan_client.zenoh_drive import _RobotDrive

log = logging.getLogger("wayplan_client.zenoh")

StreamItem = Accepted | Progress | PlanResult
_PLANNERS = TypeAdapter(list[PlannerInfo])
_AVOIDERS = TypeAdapter(list[AvoiderInfo])
# Error codes worth another replica: it is overloaded or shutting down.
_RETRY_CODES = frozenset({"BUSY"})


class _Failover(Exception):
    """This attempt failed in a way another replica may not: try the next one."""

    def __init__(self, error: WayplanError) -> None:
        super().__init__(error.message)
        self.error = error


def client_config(
    connect: Sequence[str], *, mode: str = "peer", listen: Sequence[str] = ()
) -> zenoh.Config:
    """A config that connects to ``connect`` only: no multicast scouting, no listener."""
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    config.insert_json5("scouting/multicast/enabled", "false")
    if mode != "client":
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    return config


class ZenohClient:
    """``plan``, ``plan_stream``, ``validate_path`` and ``planners`` over Zenoh, and a
    robot's command stream on its robot channel (``drive``, ``drive_async``, ``stop``).

    Give ``connect`` endpoints (the service's listener, or a router), a ready
    ``config``, or an open ``session`` (which the client then leaves open on close).
    ``timeout_s`` bounds each attempt; ``max_attempts`` replicas are tried per call.
    ``answered`` counts the results each replica sent.
    """

    def __init__(
        self,
        connect: str | Sequence[str] = ("tcp/127.0.0.1:7447",),
        *,
        namespace: str = "wayplan",
        mode: str = "peer",
        config: zenoh.Config | None = None,
        session: zenoh.Session | None = None,
        timeout_s: float = 30.0,
        discovery_timeout_s: float = 5.0,
        max_attempts: int = 3,
    ) -> None:
        if isinstance(connect, str):
            connect = [part.strip() for part in connect.split(",") if part.strip()]
        self.keys = Keys(namespace)
        self.timeout_s = timeout_s
        self.discovery_timeout_s = discovery_timeout_s
        self.max_attempts = max(1, max_attempts)
        self.answered: Counter[str] = Counter()
        self._watchers: dict[str, set[_Watch]] = {}
        self._drives: set[_RobotDrive] = set()
        self._turn = 0
        self._own_session = session is None
        self._session = session or zenoh.open(config or client_config(connect, mode=mode))
        # Its condition also guards the watchers and the turn.
        self._live = LiveReplicas(self._session, self.keys, on_change=self._replica_changed)

    # ------------------------------------------------------------- the API

    def plan(self, request: PlanRequest | dict | None = None, /, **fields: Any) -> PlanResult:
        """Plan a path; returns the final result (the stream's last reply)."""
        for item in self.plan_stream(request, **fields):
            if isinstance(item, PlanResult):
                return item
        raise WayplanError(PROTOCOL, "the plan stream ended without a result")

    def plan_stream(
        self, request: PlanRequest | dict | None = None, /, **fields: Any
    ) -> Iterator[StreamItem]:
        """Yield ``Accepted``, then ``Progress`` (at most every 100 ms), then ``PlanResult``.

        After a failover the new replica's ``Accepted`` follows the old one's replies.
        """
        payload = _requests.body(request, fields)
        for kind, body, replica in self._exchange("plan", payload):
            if kind == KIND_ACCEPTED:
                yield _parse(Accepted, body, replica)
            elif kind == KIND_PROGRESS:
                yield _parse(Progress, body, replica)
            else:
                yield _parse(PlanResult, body, replica)

    def validate_path(
        self, request: ValidatePathRequest | dict | None = None, /, **fields: Any
    ) -> ValidatePathResult:
        return self._single("validate-path", _requests.body(request, fields), ValidatePathResult)

    def step(self, request: StepRequest | dict | None = None, /, **fields: Any) -> StepResult:
        """One online-avoider step on the ``step`` queryable; send ``result.state`` with
        the next one (any replica that shares WAYPLAN_STATE_KEY can serve it)."""
        return self._single("step", _requests.body(request, fields), StepResult)

    def planners(self) -> list[PlannerInfo]:
        return self._single("planners", None, _PLANNERS)

    # ------------------------------------------------- robot command streams

    def drive(
        self,
        robot_id: str,
        request: PlanRequest | dict | None = None,
        /,
        *,
        heartbeat_interval_s: float | None = None,
        rerequest: Rerequest | None = None,
        timeout_s: float | None = None,
        **fields: Any,
    ) -> RobotDrive:
        """Publish ``request`` on ``robot_id``'s robot channel and iterate what its
        owning replica publishes for it: ``RobotStatus`` ACCEPTED, the path
        (``PlanResult``), one ``StreamCommand`` per ``cmd_vel`` (when the request has
        ``commands``), and the final ``RobotStatus``, after which the iteration ends.

        While it is open it heartbeats on ``<ns>/robot/<id>/heartbeat`` every
        ``heartbeat_interval_s`` (default: a quarter of the request's
        ``commands.heartbeat_timeout_s``). Closing it before the final status stops the
        stream. ``timeout_s`` (default: the client's) bounds the wait for each message.

        If the owning replica leaves before the final status (its liveliness token
        goes, or it shuts down and ends the stream with CANCELED), ``rerequest(last
        request as a dict)`` gives the request to publish instead (e.g. the start moved
        to the robot's pose), under a new ``request_id``; the iteration goes on with the
        new owner's ACCEPTED, path and commands. Without ``rerequest`` (or when it
        returns None) the iteration raises ``WayplanError(UNAVAILABLE)``.
        """
        return RobotDrive(
            self,
            robot_id,
            request,
            fields,
            heartbeat_interval_s=heartbeat_interval_s,
            rerequest=rerequest,
            timeout_s=timeout_s,
        )

    def drive_async(
        self,
        robot_id: str,
        request: PlanRequest | dict | None = None,
        /,
        *,
        heartbeat_interval_s: float | None = None,
        rerequest: Rerequest | None = None,
        timeout_s: float | None = None,
        **fields: Any,
    ) -> AsyncRobotDrive:
        """:meth:`drive` as an async iterator (``async for``); call it on the loop."""
        return AsyncRobotDrive(
            self,
            robot_id,
            request,
            fields,
            heartbeat_interval_s=heartbeat_interval_s,
            rerequest=rerequest,
            timeout_s=timeout_s,
        )

    def stop(self, robot_id: str, request_id: str | None = None) -> None:
        """Publish on ``<ns>/robot/<id>/stop``: the owner publishes a zero Twist and ends
        the robot's stream with STOPPED (with ``request_id``: only that request's)."""
        payload = b"" if request_id is None else json.dumps({"request_id": request_id})
        self._session.put(self.keys.robot_stop(robot_id), payload)

    @property
    def session(self) -> zenoh.Session:
        return self._session

    def _add_drive(self, drive: _RobotDrive) -> None:
        with self._live.changed:
            self._drives.add(drive)

    def _remove_drive(self, drive: _RobotDrive) -> None:
        with self._live.changed:
            self._drives.discard(drive)

    def avoiders(self) -> list[AvoiderInfo]:
        return self._single("avoiders", None, _AVOIDERS)

    def _single(
        self, service: str, payload: bytes | None, model: type[BaseModel] | TypeAdapter
    ) -> Any:
        """The one reply of a query that has no stream."""
        for _, body, replica in self._exchange(service, payload):
            return _parse(model, body, replica)
        raise WayplanError(PROTOCOL, f"{service} ended without a result")

    def replicas(self) -> list[str]:
        """The replicas whose liveliness token is up, sorted."""
        return self._live.sorted()

    def wait_for_replicas(self, count: int = 1, timeout_s: float = 10.0) -> bool:
        """Wait until at least ``count`` replicas are live; False on timeout."""
        return self._live.wait_for(lambda live: len(live) >= count, timeout_s)

    def close(self) -> None:
        self._live.close()
        if self._own_session:
            self._session.close()

    def __enter__(self) -> ZenohClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------- replicas

    def _replica_changed(self, replica: str, alive: bool) -> None:
        if not alive:
            for watch in self._watchers.get(replica, ()):
                watch.replica_left()
            for drive in self._drives:
                drive.replica_left(replica, self._live.alive)

    def _pick(self, exclude: set[str]) -> str | None:
        """The next live replica in turn, skipping ``exclude``; on a first try, waits up
        to ``discovery_timeout_s`` for a first token."""
        live = self._live
        with live.changed:
            if not live.alive and not exclude:
                live.changed.wait_for(lambda: bool(live.alive), self.discovery_timeout_s)
            candidates = sorted(live.alive - exclude)
            if not candidates:
                return None
            replica = candidates[self._turn % len(candidates)]
            self._turn += 1
            return replica

    # ---------------------------------------------------------- exchange

    def _exchange(self, service: str, payload: bytes | None) -> Iterator[tuple[str, bytes, str]]:
        """(kind, payload, replica) of each reply, failing over between replicas."""
        tried: set[str] = set()
        last: WayplanError | None = None
        for _ in range(self.max_attempts):
            replica = self._pick(tried)
            if replica is None and tried:
                break
            # No token seen at all: let Zenoh route the shared key to some replica.
            key = (
                self.keys.service(service)
                if replica is None
                else self.keys.replica_service(replica, service)
            )
            try:
                yield from self._attempt(key, payload, replica)
                return
            except _Failover as failover:
                last = failover.error
                tried.add(replica or key)
                log.info("wayplan %s on %s failed (%s); trying another replica", service, key, last)
        raise last or WayplanError(UNAVAILABLE, "no live wayplan replica to ask")

    def _attempt(
        self, key: str, payload: bytes | None, replica: str | None
    ) -> Iterator[tuple[str, bytes, str]]:
        watch = _Watch(_cancellation_token())
        finished = False
        self._watch(replica, watch)
        try:
            options: dict[str, Any] = {}
            if watch.cancel is not None:
                options["cancellation_token"] = watch.cancel
            # Zenoh's default channel, read in this thread: no thread per query. The
            # iteration ends when the replica finalises the query, when the link to it
            # drops, when ``timeout`` passes (after a "Timeout" error reply) or when the
            # replica's token goes away (_Watch cancels the get).
            replies = self._session.get(
                key,
                payload=payload,
                encoding=zenoh.Encoding.APPLICATION_JSON,
                consolidation=zenoh.ConsolidationMode.NONE,
                timeout=self.timeout_s,
                **options,
            )
            for reply in replies:
                sample = reply.ok
                if sample is None:
                    error = _reply_error(reply.err, replica)
                    if error.code in _RETRY_CODES or error.code == TIMEOUT:
                        raise _Failover(error)
                    raise error
                attachment = sample.attachment
                fields = parse_attachment(attachment.to_bytes() if attachment else None)
                kind = fields.get("kind", KIND_RESULT)
                answered_by = fields.get("replica", replica or "")
                if kind == KIND_RESULT:
                    finished = True
                    with self._live.changed:
                        self.answered[answered_by] += 1
                yield kind, sample.payload.to_bytes(), answered_by
                if finished:
                    return
            why = (
                f"replica {replica} left while answering"
                if watch.gone
                else f"{key} finished without a result (no replica there, or it died)"
            )
            raise _Failover(WayplanError(UNAVAILABLE, why, replica=replica))
        finally:
            if watch.cancel is not None and not finished:
                watch.cancel.cancel()
            self._unwatch(replica, watch)

    def _watch(self, replica: str | None, watch: _Watch) -> None:
        if replica is not None:
            with self._live.changed:
                self._watchers.setdefault(replica, set()).add(watch)

    def _unwatch(self, replica: str | None, watch: _Watch) -> None:
        if replica is not None:
            with self._live.changed:
                self._watchers.get(replica, set()).discard(watch)


class _Watch:
    """One attempt in flight on a replica; cancelled when that replica's token goes away."""

    __slots__ = ("cancel", "gone")

    def __init__(self, cancel: Any) -> None:
        self.cancel = cancel
        self.gone = False

    def replica_left(self) -> None:
        self.gone = True
        if self.cancel is not None:
            self.cancel.cancel()


def _reply_error(reply_error: zenoh.ReplyError | None, replica: str | None) -> WayplanError:
    body = reply_error.payload.to_bytes() if reply_error is not None else b""
    error = WayplanError.from_body(body, replica=replica)
    if error.code == PROTOCOL and body.strip().lower() == b"timeout":
        # Zenoh itself answers "Timeout" when the get's timeout passes.
        return WayplanError(TIMEOUT, "the query timed out", replica=replica)
    return error


def _cancellation_token() -> Any:
    token_type = getattr(zenoh, "CancellationToken", None)  # unstable in zenoh-python
    return token_type() if token_type is not None else None


def _parse(model: type[BaseModel] | TypeAdapter, body: bytes, replica: str | None) -> Any:
    try:
        if isinstance(model, TypeAdapter):
            return model.validate_json(body)
        return model.model_validate_json(body)
    except ValueError as exc:  # pydantic's ValidationError is a ValueError
        raise WayplanError(PROTOCOL, f"malformed reply: {exc}", replica=replica) from None
