"""A robot's command stream over Zenoh, as ``ZenohClient.drive`` and ``drive_async``
give it: subscribe to the robot's keys, publish the plan request, heartbeat in the
background, and yield what the owning replica publishes for that request, in order.

    RobotStatus ACCEPTED -> PlanResult (the path) -> StreamCommand ... -> RobotStatus (final)

``docs/zenoh.md`` ("Command streams") is the protocol. Messages of other requests for
the same robot (an older, superseded stream) are not yielded: everything is matched
by ``request_id``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import queue
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import zenoh
from pydantic import BaseModel

from wayplan.models import CommandsRequest, PlanRequest, PlanResult, Twist
from wayplan.transports.zenoh.protocol import (
    KIND_CMD_VEL,
    STATUS_ACCEPTED,
    RobotStatus,
    owner,
    parse_attachment,
)
from wayplan_client import _requests
from wayplan_client.errors import PROTOCOL, TIMEOUT, UNAVAILABLE, WayplanError

if TYPE_CHECKING:
    from wayplan_client.zenoh import ZenohClient

log = logging.getLogger("wayplan_client.zenoh")

# The default heartbeat_timeout_s of a request's commands, when it does not set one.
DEFAULT_HEARTBEAT_TIMEOUT_S = CommandsRequest.model_fields["heartbeat_timeout_s"].default
# Heartbeats go out this many times per timeout, so one lost message costs nothing.
HEARTBEATS_PER_TIMEOUT = 4
# After the owning replica left, wait this long before publishing the request again, so
# the replicas that remain have seen the token go and agree on the new owner.
REREQUEST_DELAY_S = 0.3
# A stream's final status that a replica shutting down publishes (the client may re-request).
_SHUTDOWN = "CANCELED"
# What the drive reads under <ns>/robot/<id>/.
_SUFFIXES = frozenset({"path", "status", "cmd_vel"})

Rerequest = Callable[[dict[str, Any]], "PlanRequest | dict[str, Any] | None"]


@dataclass(frozen=True, slots=True)
class StreamCommand:
    """One velocity command of a robot's stream: the Twist from ``cmd_vel`` and its
    attachment's fields. ``seq`` is 0, 1, 2, ... within the stream, and None for the
    zero Twist that ends a stopped stream (stop, lost heartbeat, shutdown)."""

    twist: Twist
    seq: int | None
    t: float | None  # s after the stream's first command it was due
    request_id: str
    replica: str
    received: float  # time.monotonic() when the client received it

    @property
    def linear(self) -> float:
        """m/s forward (``twist.linear.x``)."""
        return self.twist.linear.x

    @property
    def angular(self) -> float:
        """rad/s (``twist.angular.z``)."""
        return self.twist.angular.z


DriveItem = RobotStatus | PlanResult | StreamCommand


class _RobotDrive:
    """What the sync and async drives share: keys, subscriptions, heartbeat, matching."""

    def __init__(
        self,
        client: ZenohClient,
        robot_id: str,
        request: PlanRequest | dict[str, Any] | None,
        fields: dict[str, Any],
        *,
        heartbeat_interval_s: float | None,
        rerequest: Rerequest | None,
        timeout_s: float | None,
    ) -> None:
        self.robot_id = robot_id
        self._client = client
        self._keys = client.keys
        self._session = client.session
        self._rerequest = rerequest
        self.timeout_s = client.timeout_s if timeout_s is None else timeout_s
        self.request = _request_dict(request, fields)
        self.request_id: str = self.request["request_id"]
        self.replica: str | None = None  # the owner, from the first status
        self.final: RobotStatus | None = None
        self.commands_received = 0
        self.attempts = 1
        self._closed = False
        self._heartbeat_interval = _heartbeat_interval(self.request, heartbeat_interval_s)
        self._heartbeat_stop = threading.Event()
        self._heartbeat: threading.Thread | None = None
        self._subscribers: list[Any] = []

    # ------------------------------------------------------------- start

    def _start(self) -> None:
        """Subscribe, publish the request (once a replica is seen), start heartbeats."""
        client = self._client
        try:
            # One subscriber for path, status and cmd_vel: zenoh-python runs each
            # subscriber's callbacks on a thread of its own, so only one keeps the order.
            self._subscribers.append(
                self._session.declare_subscriber(
                    f"{self._keys.namespace}/robot/{self.robot_id}/*", self._on_sample
                )
            )
            # A replica's token arrives after its subscriptions: once it is seen, the
            # request reaches the owner.
            if not client.wait_for_replicas(1, client.discovery_timeout_s):
                raise WayplanError(UNAVAILABLE, "no live wayplan replica to drive with")
            client._add_drive(self)
            self._publish_request()
            if self._heartbeat_interval is not None:
                self._heartbeat = threading.Thread(
                    target=self._beat, name=f"heartbeat-{self.robot_id}", daemon=True
                )
                self._heartbeat.start()
        except BaseException:
            self._close_quietly()
            raise

    def _publish_request(self) -> None:
        self._session.put(
            self._keys.robot_request(self.robot_id),
            json.dumps(self.request),
            encoding=zenoh.Encoding.APPLICATION_JSON,
        )

    def _beat(self) -> None:
        key = self._keys.robot_heartbeat(self.robot_id)
        interval = self._heartbeat_interval
        assert interval is not None
        while not self._heartbeat_stop.is_set():
            try:
                self._session.put(key, b"")
            except zenoh.ZError:  # the session closed under us
                return
            self._heartbeat_stop.wait(interval)

    # ------------------------------------------------------------ inputs

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """Zenoh callback: hand the raw message to the consumer, nothing else."""
        attachment = sample.attachment
        self._put(
            (
                str(sample.key_expr).rsplit("/", 1)[1],
                sample.payload.to_bytes(),
                parse_attachment(attachment.to_bytes() if attachment else None),
                time.monotonic(),
            )
        )

    def replica_left(self, replica: str, live: set[str]) -> None:
        """The client saw ``replica``'s token go (called under the live set's lock)."""
        ours = self.replica or owner(self.robot_id, live | {replica})
        if ours == replica and self.final is None:
            self._put(("lost", replica))

    def _put(self, raw: tuple) -> None:
        raise NotImplementedError

    # ---------------------------------------------------------- matching

    def _handle(self, raw: tuple) -> DriveItem | None:
        """The item for one raw message, or None if it is not for this request. Sets
        ``final`` on the request's last status."""
        if raw[0] == "lost":
            return self._lost(f"replica {raw[1]} that ran robot {self.robot_id}'s stream left")
        key, body, fields, received = raw
        if key not in _SUFFIXES:
            return None  # our own heartbeats and stops
        try:
            if key == "cmd_vel":
                if fields.get("kind", KIND_CMD_VEL) != KIND_CMD_VEL:
                    return None
                if fields.get("request_id") != self.request_id:
                    return None  # another request's, or the step channel's
                self.commands_received += 1
                seq, t = fields.get("seq"), fields.get("t")
                return StreamCommand(
                    Twist.model_validate_json(body),
                    None if seq is None else int(seq),
                    None if t is None else float(t),
                    self.request_id,
                    fields.get("replica", ""),
                    received,
                )
            if key == "path":
                result = PlanResult.model_validate_json(body)
                return result if result.request_id == self.request_id else None
            if key == "status":
                status = RobotStatus.model_validate_json(body)
                # A request refused before it was read (BUSY) has no id: it is ours.
                if status.request_id not in (self.request_id, None):
                    return None
                if status.request_id is None and status.status == STATUS_ACCEPTED:
                    return None
                self.replica = status.replica
                if status.status != STATUS_ACCEPTED:
                    if status.status == _SHUTDOWN and self._rerequest is not None:
                        return self._lost(f"replica {status.replica} shut down")
                    self.final = status
                return status
        except ValueError as exc:  # pydantic's ValidationError is a ValueError
            raise WayplanError(PROTOCOL, f"malformed {key} message: {exc}") from None
        return None

    def _lost(self, why: str) -> None:
        """The owning replica is gone: re-request (if asked to), else UNAVAILABLE."""
        replica = self.replica
        if self._rerequest is None:
            raise WayplanError(UNAVAILABLE, why, replica=replica)
        again = self._rerequest(dict(self.request))
        if again is None:
            raise WayplanError(UNAVAILABLE, why, replica=replica)
        request = _request_dict(again, {})
        if request["request_id"] == self.request_id:
            request["request_id"] = uuid.uuid4().hex
        log.info("%s; publishing robot %s's request again", why, self.robot_id)
        self.request, self.request_id, self.replica = request, request["request_id"], None
        self.attempts += 1
        time.sleep(REREQUEST_DELAY_S)
        self._publish_request()
        return None

    # ------------------------------------------------------------- close

    def stop(self) -> None:
        """Stop this stream now: the owner publishes a zero Twist and STOPPED."""
        self._client.stop(self.robot_id, self.request_id)

    def _close_quietly(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._heartbeat_stop.set()
        if self.final is None:  # ended early by the caller: stop the stream now
            with contextlib.suppress(zenoh.ZError):
                self.stop()
        self._client._remove_drive(self)
        for subscriber in self._subscribers:
            with contextlib.suppress(zenoh.ZError):
                subscriber.undeclare()
        self._subscribers = []
        if self._heartbeat is not None and self._heartbeat is not threading.current_thread():
            self._heartbeat.join(timeout=2.0)


class RobotDrive(_RobotDrive):
    """``for item in client.drive(robot_id, request)``: the stream, iterated (blocking).

    Use it in a ``with`` block or call :meth:`close`: closing before the final status
    stops the stream (a stop for this request, and no more heartbeats).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._queue: queue.SimpleQueue[tuple] = queue.SimpleQueue()
        self._start()

    def _put(self, raw: tuple) -> None:
        self._queue.put(raw)

    def __iter__(self) -> RobotDrive:
        return self

    def __next__(self) -> DriveItem:
        while self.final is None and not self._closed:
            try:
                raw = self._queue.get(timeout=self.timeout_s)
            except queue.Empty:
                self.close()
                raise WayplanError(
                    TIMEOUT, f"nothing for robot {self.robot_id} in {self.timeout_s:g} s"
                ) from None
            try:
                item = self._handle(raw)
            except WayplanError:
                self.close()
                raise
            if item is not None:
                if self.final is not None:
                    self.close()
                return item
        self.close()
        raise StopIteration

    def close(self) -> None:
        self._close_quietly()

    def __enter__(self) -> RobotDrive:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class AsyncRobotDrive(_RobotDrive):
    """``async for item in client.drive_async(robot_id, request)``: the same stream on
    an asyncio loop (create it in a coroutine). Close with ``await drive.aclose()`` or
    ``async with``."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._loop = asyncio.get_running_loop()
        self._queue: asyncio.Queue[tuple] = asyncio.Queue()
        self._start()

    def _put(self, raw: tuple) -> None:
        with contextlib.suppress(RuntimeError):  # the loop is closed: nobody listens
            self._loop.call_soon_threadsafe(self._queue.put_nowait, raw)

    def __aiter__(self) -> AsyncRobotDrive:
        return self

    async def __anext__(self) -> DriveItem:
        while self.final is None and not self._closed:
            try:
                raw = await asyncio.wait_for(self._queue.get(), self.timeout_s)
            except TimeoutError:
                await self.aclose()
                raise WayplanError(
                    TIMEOUT, f"nothing for robot {self.robot_id} in {self.timeout_s:g} s"
                ) from None
            try:
                if raw[0] in ("lost", "status"):  # a status may re-request, which sleeps
                    item = await asyncio.to_thread(self._handle, raw)
                else:
                    item = self._handle(raw)
            except WayplanError:
                await self.aclose()
                raise
            if item is not None:
                if self.final is not None:
                    await self.aclose()
                return item
        await self.aclose()
        raise StopAsyncIteration

    async def aclose(self) -> None:
        await asyncio.to_thread(self._close_quietly)

    async def __aenter__(self) -> AsyncRobotDrive:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()


def _request_dict(request: PlanRequest | dict[str, Any] | None, fields: dict[str, Any]) -> dict:
    """The request as a JSON-ready dict, with a ``request_id`` (a new uuid4 hex if none)."""
    if isinstance(request, BaseModel):
        request = request.model_dump(mode="json", by_alias=True, exclude_unset=True)
    merged = json.loads(_requests.body(request, fields))
    if not merged.get("request_id"):
        merged["request_id"] = uuid.uuid4().hex
    return merged


def _heartbeat_interval(request: dict[str, Any], interval_s: float | None) -> float | None:
    """How often to heartbeat: ``interval_s``, else a quarter of the request's
    ``commands.heartbeat_timeout_s``; None when the request asks for no watchdog."""
    commands = request.get("commands")
    if not isinstance(commands, dict):
        return interval_s
    timeout = commands.get("heartbeat_timeout_s", DEFAULT_HEARTBEAT_TIMEOUT_S)
    if interval_s is not None:
        return interval_s
    if not isinstance(timeout, int | float) or timeout <= 0:
        return None
    return timeout / HEARTBEATS_PER_TIMEOUT
