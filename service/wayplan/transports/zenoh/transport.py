"""The Zenoh adapter: one session, its queryables and robot channels, and the handlers.

Thin like the HTTP one: decode with :mod:`wayplan.transports.codec`, call the engine
on the shared :class:`~wayplan.workers.WorkerPool`, encode. Zenoh callbacks only
check the payload size and submit; decoding, planning and every reply happen on a
worker thread, which keeps the :class:`zenoh.Query` alive until it has replied and
then drops it (finalising the query for the client). ``docs/zenoh.md`` is the
protocol; :mod:`wayplan.transports.zenoh.protocol` holds its keys and models.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import zenoh
from pydantic import TypeAdapter

from wayplan.engine import Engine
from wayplan.errors import Busy, ErrorCode, PayloadTooLarge, PlanStatus, RequestError
from wayplan.models import (
    AvoiderInfo,
    PlannerInfo,
    PlanRequest,
    StepRequest,
    StepResult,
    Twist,
    ValidatePathRequest,
)
from wayplan.settings import WayplanSettings
from wayplan.transports import codec
from wayplan.transports.streams import checked_plan, progress_reporter
from wayplan.transports.zenoh.command_streams import CommandScheduler, CommandStream, StreamBook
from wayplan.transports.zenoh.config import build_config
from wayplan.transports.zenoh.jobs import Job, JobBook, ms
from wayplan.transports.zenoh.logs import log_line, quietly
from wayplan.transports.zenoh.payloads import JSON, check_encoding, peek_request_id
from wayplan.transports.zenoh.protocol import (
    KIND_ACCEPTED,
    KIND_CMD_VEL,
    KIND_ERROR,
    KIND_PROGRESS,
    KIND_RESULT,
    SERVICES,
    STEP_SERVICES,
    Accepted,
    Keys,
    Progress,
    RobotStatus,
    attachment,
    check_chunk,
    owner,
)
from wayplan.transports.zenoh.replicas import LiveReplicas
from wayplan.workers import WorkerPool

log = logging.getLogger("wayplan.zenoh")

_PLANNERS = TypeAdapter(list[PlannerInfo])
_AVOIDERS = TypeAdapter(list[AvoiderInfo])


class ZenohTransport:
    """One Zenoh session serving the shared and the per-replica keys.

    ``start()`` opens the session and declares everything; ``close()`` stops new
    work, lets in-flight work finish within the grace period (then cancels it),
    undeclares the liveliness token and closes the session.
    """

    progress_interval_s = 0.1

    def __init__(
        self,
        settings: WayplanSettings,
        engine: Engine,
        pool: WorkerPool,
        step_pool: WorkerPool | None = None,
    ) -> None:
        self.settings = settings
        self.engine = engine
        self.pool = pool
        self.keys = Keys(settings.zenoh_namespace)
        self.replica_id = check_chunk(settings.replica_id, "replica id")
        self._lock = threading.Lock()  # guards the session's close
        self._jobs = JobBook(pool, self._answer_dropped)
        # Steps have their own lane: a 10-20 Hz control loop never queues behind plans.
        self._own_step_pool = step_pool is None
        self.step_pool = step_pool or WorkerPool.for_steps(settings)
        self._step_jobs = JobBook(self.step_pool, self._answer_dropped)
        self._session: zenoh.Session | None = None
        self._declared: list[Any] = []
        self._live: LiveReplicas | None = None
        self._token: zenoh.LivelinessToken | None = None
        # Robot command streams: each robot's current one, and the thread that paces them.
        self._streams = StreamBook(_RobotPublisher(self))
        # Realtime streams on one scheduler; streams sent as fast as possible on another,
        # since they wait for slow receivers (lossless) and must not delay the paced ones.
        self._paced = CommandScheduler("wayplan-cmd-paced")
        self._bulk = CommandScheduler("wayplan-cmd-bulk")
        self._services: dict[str, Callable[[Job, bytes], str]] = {
            "plan": self._serve_plan,
            "validate-path": self._serve_validate_path,
            "planners": self._serve_planners,
            "step": self._serve_step,
            "avoiders": self._serve_avoiders,
        }

    # ------------------------------------------------------------ lifecycle

    @property
    def is_up(self) -> bool:
        session = self._session
        return self._jobs.accepting and session is not None and not session.is_closed()

    def start(self) -> None:
        if self._session is not None:
            raise RuntimeError("the Zenoh transport is already started")
        session = zenoh.open(build_config(self.settings))
        self._session = session
        try:
            # Peers first, so the robot-channel owner is known before requests arrive.
            self._live = LiveReplicas(
                session, self.keys, always=[self.replica_id], on_change=self._replica_changed
            )
            self._jobs.open()
            self._step_jobs.open()
            for service in SERVICES:
                for key in (
                    self.keys.service(service),
                    self.keys.replica_service(self.replica_id, service),
                ):
                    # complete=True: Zenoh sends a query on the shared key to one replica.
                    queryable = session.declare_queryable(
                        key, partial(self._on_query, key, service), complete=True
                    )
                    self._declared.append(queryable)
            for key, channel in (
                (self.keys.robot_request_any, "plan"),
                (self.keys.robot_step_request_any, "step"),
            ):
                self._declared.append(
                    session.declare_subscriber(key, partial(self._on_robot_request, channel))
                )
            self._paced.start()
            self._bulk.start()
            self._declared.append(
                session.declare_subscriber(self.keys.robot_stop_any, self._on_robot_stop)
            )
            self._declared.append(
                session.declare_subscriber(self.keys.robot_heartbeat_any, self._on_heartbeat)
            )
            self._token = session.liveliness().declare_token(self.keys.alive(self.replica_id))
        except BaseException:
            self._jobs.stop()
            self._step_jobs.stop()
            self._paced.close()
            self._bulk.close()
            self._session, self._declared, self._live = None, [], None
            quietly(session.close)
            raise
        settings = self.settings
        where = (
            f"config file {settings.zenoh_config_file}"
            if settings.zenoh_config_file
            else f"mode {settings.zenoh_mode}, listen {','.join(settings.zenoh_listen) or '-'}, "
            f"connect {','.join(settings.zenoh_connect) or '-'}"
        )
        log.info("zenoh replica %s up under %s/: %s", self.replica_id, self.keys.namespace, where)

    def close(self, grace_s: float = 5.0) -> None:
        with self._lock:
            session = self._session
            if session is None:
                return
            self._jobs.stop()
            self._step_jobs.stop()
            declared, self._declared = self._declared, []
        for entity in declared:  # stop taking new work
            quietly(entity.undeclare)
        self._jobs.drain(grace_s)
        self._step_jobs.drain(grace_s)
        # Streams still pacing commands end now: a zero Twist and CANCELED each.
        ended = self._streams.end_all(PlanStatus.CANCELED)
        if ended:
            log.info("zenoh shutdown: ended %d robot command stream(s)", ended)
        self._paced.close()
        self._bulk.close()
        if self._paced.lateness.fired:
            log_line(
                logging.INFO,
                self.replica_id,
                event="command_scheduler",
                **self._paced.lateness.summary(),
                passes=self._paced.passes,
            )
        if self._own_step_pool:
            self.step_pool.shutdown(wait=False)
        if self._token is not None:
            quietly(self._token.undeclare)
            self._token = None
        if self._live is not None:
            self._live.close()
        quietly(session.close)
        self._session = None
        log.debug("zenoh replica %s closed", self.replica_id)  # the service logs its stop

    def wait_idle(self, timeout_s: float) -> bool:
        """Wait until no job of this transport is queued or running; False on timeout."""
        deadline = time.monotonic() + timeout_s
        return self._jobs.wait_idle(timeout_s) and self._step_jobs.wait_idle(
            max(0.0, deadline - time.monotonic())
        )

    # ------------------------------------------------------------- replicas

    def live_replicas(self) -> list[str]:
        live = self._live
        return live.sorted() if live is not None else [self.replica_id]

    def owns(self, robot_id: str) -> bool:
        return owner(robot_id, self.live_replicas()) == self.replica_id

    def _replica_changed(self, replica: str, alive: bool) -> None:
        assert self._live is not None
        log.info("zenoh replicas now %s", ",".join(sorted(self._live.alive)))

    # ------------------------------------------------------------ admission

    def _answer_dropped(self, job: Job, busy: Busy) -> None:
        """A job that never ran (the pool or close() dropped it) gets BUSY."""
        if job.query is not None:
            self._reply_error(job.query, busy)
            quietly(job.query.drop)
        elif job.robot_id is not None and job.service == "robot-step":
            self._publish_step_error(job.robot_id, busy)
        elif job.stream is not None:
            job.stream.fail(None, busy.code.value, busy.message, busy.details)

    def _check_size(self, size: int) -> None:
        limit = self.settings.max_body_bytes
        if size > limit:
            raise PayloadTooLarge.over(size, limit, "payload")

    # -------------------------------------------------------------- queries

    def _on_query(self, key: str, service: str, query: zenoh.Query) -> None:
        """Zenoh callback: size check and hand-off only; never blocks, never raises."""
        payload = query.payload
        size = len(payload) if payload is not None else 0
        try:
            self._check_size(size)
            book = self._step_jobs if service in STEP_SERVICES else self._jobs
            book.admit(Job(key, service, size, query=query), self._run_query)
        except RequestError as exc:
            self._log(
                logging.WARNING, key=key, bytes=size, status=exc.code.value, error=exc.message[:200]
            )
            self._reply_error(query, exc)
            quietly(query.drop)

    def _run_query(self, job: Job) -> None:
        query = job.query
        assert query is not None
        job.fields.update(key=job.key, bytes=job.size, queue_ms=ms(job.received))
        level = logging.INFO
        try:
            check_encoding(query.encoding)
            payload = query.payload
            body = payload.to_bytes() if payload is not None else b""
            job.fields["status"] = self._services[job.service](job, body)
        except RequestError as exc:
            level = logging.WARNING
            job.fields.update(status=exc.code.value, error=exc.message[:200])
            self._reply_error(query, exc)
        except Exception as exc:  # a bug, never the client's input: answer INTERNAL
            log.exception("zenoh query on %s failed", job.key)
            job.fields["status"] = ErrorCode.INTERNAL.value
            self._reply_error(query, exc)
        finally:
            quietly(query.drop)  # finalise: the client's get ends here
            job.fields["total_ms"] = ms(job.received)
            self._log(level, **job.fields)

    def _reply(self, job: Job, kind: str, body: bytes) -> None:
        assert job.query is not None
        ok = quietly(
            job.query.reply,
            job.key,
            body,
            encoding=JSON,
            attachment=attachment(kind, self.replica_id),
        )
        if not ok:
            job.cancel.set()  # nobody to send the rest to

    def _reply_error(self, query: zenoh.Query, exc: Exception) -> None:
        quietly(query.reply_err, codec.encode_json(codec.error_body(exc)), encoding=JSON)

    def _checked_plan(self, job: Job, body: bytes) -> PlanRequest:
        """The plan request in ``body``, with an id (its own or a new one). A malformed
        request, an unknown planner or bad options raise here, before "accepted"."""
        request = checked_plan(body, uuid.uuid4().hex)
        job.fields.update(request_id=request.request_id, planner=request.planner)
        return request

    def _serve_plan(self, job: Job, body: bytes) -> str:
        request = self._checked_plan(job, body)
        rid = request.request_id
        assert rid is not None
        accepted = Accepted(request_id=rid, replica=self.replica_id, planner=request.planner)
        self._reply(job, KIND_ACCEPTED, codec.encode(accepted))
        result = self.engine.plan(
            request,
            cancel=job.cancel,
            on_progress=self._progress_reporter(job, rid),
            notes=job.fields,
        )
        job.fields["planning_time_ms"] = round(result.planning_time_ms, 3)
        self._reply(job, KIND_RESULT, codec.encode(result))
        return result.status.value

    def _progress_reporter(self, job: Job, request_id: str) -> Callable[[int], None]:
        def send(progress: Progress) -> None:
            self._reply(job, KIND_PROGRESS, codec.encode(progress))

        return progress_reporter(
            send, request_id, self.replica_id, job.received, self.progress_interval_s
        )

    def _serve_validate_path(self, job: Job, body: bytes) -> str:
        request = codec.decode(ValidatePathRequest, body)
        result = self.engine.validate_path(request, notes=job.fields)
        self._reply(job, KIND_RESULT, codec.encode(result))
        return "VALID" if result.valid else "INVALID"

    def _serve_planners(self, job: Job, body: bytes) -> str:
        del body  # like GET /v1/planners, the query takes no payload
        self._reply(job, KIND_RESULT, _PLANNERS.dump_json(self.engine.planners()))
        return "OK"

    def _serve_step(self, job: Job, body: bytes) -> str:
        result = self._step(job, body)
        self._reply(job, KIND_RESULT, codec.encode(result))
        return result.status.value

    def _step(self, job: Job, body: bytes) -> StepResult:
        request = codec.decode(StepRequest, body)
        job.fields.update(request_id=request.request_id, avoider=request.avoider)
        result = self.engine.step(request)
        job.fields["step_time_ms"] = round(result.step_time_ms, 3)
        return result

    def _serve_avoiders(self, job: Job, body: bytes) -> str:
        del body  # like GET /v1/avoiders
        self._reply(job, KIND_RESULT, _AVOIDERS.dump_json(self.engine.avoiders()))
        return "OK"

    # ------------------------------------------------------- robot channels

    def _robot_of(self, key: str, suffix: str) -> str | None:
        """The concrete robot id in ``<ns>/robot/<id>/<suffix>``, or None (logged)."""
        robot = self.keys.robot_of(key, suffix)
        if robot is None or any(c in robot for c in "*$?#"):
            log.warning("zenoh: ignoring a message on %s (no concrete robot id)", key)
            return None
        return robot

    def _on_robot_request(self, channel: str, sample: zenoh.Sample) -> None:
        """Zenoh callback for ``<ns>/robot/*/{plan,step}/request``: only the owner takes it.
        The size is checked first, so an oversized payload costs no ownership lookup. A
        plan request supersedes the robot's running stream at once, while it queues."""
        key = str(sample.key_expr)
        robot = self._robot_of(key, f"{channel}/request")
        if robot is None:
            return
        payload = sample.payload
        size = len(payload)
        step = channel == "step"
        stream: CommandStream | None = None
        try:
            # The size first: cheap, and it needs no view of the replicas.
            self._check_size(size)
            if not self.owns(robot):
                return
            job = Job(
                key,
                "robot-step" if step else "robot",
                size,
                payload=payload,
                encoding=sample.encoding,
                robot_id=robot,
            )
            if step:
                self._step_jobs.admit(job, self._run_robot_step)
            else:
                stream = self._streams.begin(robot)
                job.stream, job.cancel = stream, stream.cancel
                self._jobs.admit(job, self._run_robot)
        except RequestError as exc:
            if not self.owns(robot):  # one status for the robot, from its owner
                return
            self._log(
                logging.WARNING,
                key=key,
                robot_id=robot,
                bytes=size,
                status=exc.code.value,
                error=exc.message[:200],
            )
            if step:
                self._publish_step_error(robot, exc)
            elif stream is not None:
                stream.fail(None, exc.code.value, exc.message, exc.details)
            else:
                self._publish_status(robot, None, exc.code.value, exc.message, exc.details)

    def _run_robot_step(self, job: Job) -> None:
        """A step on the robot channel: the Twist on ``cmd_vel``, the whole result on
        ``step/status``. Any error publishes a zero Twist first: a robot whose step
        failed must not keep driving on its last command."""
        robot = job.robot_id
        assert robot is not None and job.payload is not None
        job.fields.update(key=job.key, robot_id=robot, bytes=job.size, queue_ms=ms(job.received))
        level = logging.INFO
        try:
            check_encoding(job.encoding)
            result = self._step(job, job.payload.to_bytes())
            command = codec.encode(result.command)
            self._publish(self.keys.robot_cmd_vel(robot), KIND_CMD_VEL, command)
            self._publish(self.keys.robot_step_status(robot), KIND_RESULT, codec.encode(result))
            job.fields["status"] = result.status.value
        except RequestError as exc:
            level = logging.WARNING
            job.fields.update(status=exc.code.value, error=exc.message[:200])
            self._publish_step_error(robot, exc)
        except Exception as exc:  # a bug, never the robot's input
            log.exception("zenoh robot step on %s failed", job.key)
            job.fields["status"] = ErrorCode.INTERNAL.value
            self._publish_step_error(robot, exc)
        finally:
            job.fields["total_ms"] = ms(job.received)
            self._log(level, **job.fields)

    def _publish_step_error(self, robot: str, exc: Exception) -> None:
        self._publish(self.keys.robot_cmd_vel(robot), KIND_CMD_VEL, codec.encode(Twist()))
        body = codec.encode_json(codec.error_body(exc))
        self._publish(self.keys.robot_step_status(robot), KIND_ERROR, body)

    def _run_robot(self, job: Job) -> None:
        """A robot-channel plan request: ACCEPTED, plan, the path, then (asked for, and
        the plan SUCCEEDED) the commands on the scheduler, else the final status. Every
        publication goes through the request's stream, which drops them once a newer
        request, a stop or shutdown ended it."""
        robot, stream = job.robot_id, job.stream
        assert robot is not None and job.payload is not None and stream is not None
        job.fields.update(key=job.key, robot_id=robot, bytes=job.size, queue_ms=ms(job.received))
        rid: str | None = None
        level = logging.INFO
        try:
            check_encoding(job.encoding)
            body = job.payload.to_bytes()
            try:
                request = self._checked_plan(job, body)
            except RequestError:
                rid = peek_request_id(body)  # the status names the request if it can
                raise
            rid = request.request_id
            assert rid is not None
            spec = request.commands
            heartbeat_s = spec.heartbeat_timeout_s if spec is not None else None
            if not stream.open(
                rid,
                asks_commands=spec is not None,
                realtime=spec is not None and spec.realtime,
                heartbeat_timeout_s=heartbeat_s,
            ):
                job.fields["status"] = "ENDED_WHILE_QUEUED"
                return
            result = self.engine.plan(request, cancel=job.cancel, notes=job.fields)
            job.fields["planning_time_ms"] = round(result.planning_time_ms, 3)
            job.fields["status"] = result.status.value
            if not stream.publish_path(codec.encode(result)):
                job.fields["stream"] = "ended"
                return
            commands = result.commands
            if spec is None or commands is None or result.status is not PlanStatus.SUCCEEDED:
                # Commands predicted to collide or to fall short are not driven.
                stream.finish_plan(result.status.value, result.message)
                return
            job.fields["commands"] = len(commands.commands_array)
            due = stream.start_streaming(
                commands.commands_array,
                final_status=result.status.value,
                final_message=result.message,
            )
            if due is not None:
                (self._paced if spec.realtime else self._bulk).add(stream, due)
        except RequestError as exc:
            level = logging.WARNING
            job.fields.update(status=exc.code.value, error=exc.message[:200])
            stream.fail(rid, exc.code.value, exc.message, exc.details)
        except Exception:  # a bug, never the robot's input
            log.exception("zenoh robot request on %s failed", job.key)
            job.fields["status"] = ErrorCode.INTERNAL.value
            stream.fail(rid, ErrorCode.INTERNAL.value, "internal error", None)
        finally:
            job.fields["total_ms"] = ms(job.received)
            self._log(level, **job.fields)

    def _on_robot_stop(self, sample: zenoh.Sample) -> None:
        """Zenoh callback for ``<ns>/robot/*/stop``: the owner publishes a zero Twist and
        ends the robot's stream (only the one named by ``{"request_id"}``, if given)."""
        key = str(sample.key_expr)
        robot = self._robot_of(key, "stop")
        if robot is None or not self.owns(robot):
            return
        payload = sample.payload
        body = payload.to_bytes() if len(payload) <= _MAX_STOP_BYTES else b""
        named = peek_request_id(body) if body.strip() else None
        stream = self._streams.stop(robot, named)
        self._log(
            logging.INFO,
            key=key,
            robot_id=robot,
            request_id=named if stream is None else stream.request_id,
            status="STOPPED" if stream is not None else "NO_STREAM",
        )

    def _on_heartbeat(self, sample: zenoh.Sample) -> None:
        """Zenoh callback for ``<ns>/robot/*/heartbeat``: feeds the stream's watchdog."""
        robot = self.keys.robot_of(str(sample.key_expr), "heartbeat")
        if robot is not None:
            self._streams.heartbeat(robot)

    def _publish(
        self, key: str, kind: str, body: bytes, tag: bytes | None = None, **options: Any
    ) -> None:
        """Put ``body`` on ``key``; ``tag``: the attachment, if not just kind and replica."""
        session = self._session
        if session is not None:
            quietly(
                session.put,
                key,
                body,
                encoding=JSON,
                attachment=tag or attachment(kind, self.replica_id),
                **options,
            )

    def _publish_status(
        self,
        robot: str,
        request_id: str | None,
        status: str,
        message: str,
        details: Any = None,
        *,
        commands_sent: int | None = None,
        duration_s: float | None = None,
        **options: Any,
    ) -> None:
        report = RobotStatus(
            robot_id=robot,
            request_id=request_id,
            status=status,
            message=message,
            details=details,
            replica=self.replica_id,
            commands_sent=commands_sent,
            duration_s=duration_s,
        )
        self._publish(self.keys.robot_status(robot), "status", report.to_json(), **options)

    def _log(self, level: int, **fields: Any) -> None:
        log_line(level, self.replica_id, **fields)


# A stop message is at most {"request_id": "<128 characters>"}; anything longer is read
# as a plain stop.
_MAX_STOP_BYTES = 1024


@dataclass(frozen=True, slots=True)
class _CommandChannel:
    publisher: zenoh.Publisher
    prefix: str  # kind=cmd_vel;replica=...;request_id=...


class _RobotPublisher:
    """How a robot's :class:`CommandStream` publishes, on the transport's session."""

    __slots__ = ("_transport",)

    def __init__(self, transport: ZenohTransport) -> None:
        self._transport = transport

    def status(self, stream: CommandStream, status: str, message: str, **extra: Any) -> None:
        transport = self._transport
        transport._publish_status(
            stream.robot_id, stream.request_id, status, message, **extra, **_options(stream)
        )
        if "commands_sent" in extra:  # a stream's end: one log line, as a request has
            transport._log(
                logging.INFO,
                event="stream_end",
                robot_id=stream.robot_id,
                request_id=stream.request_id,
                status=status,
                realtime=stream.realtime,
                commands_sent=extra["commands_sent"],
                duration_s=extra["duration_s"],
            )

    def path(self, stream: CommandStream, body: bytes) -> None:
        transport = self._transport
        key = transport.keys.robot_path(stream.robot_id)
        transport._publish(key, KIND_RESULT, body, **_options(stream))

    def open_commands(self, stream: CommandStream) -> _CommandChannel | None:
        """A publisher on the robot's cmd_vel key (a third of a ``session.put`` per
        message) and the attachment's fixed part."""
        transport = self._transport
        session = transport._session
        if session is None:
            return None
        # Realtime: not express. The scheduler fires the streams due in a tick together,
        # and Zenoh's batching sends them in one batch per link as soon as its sender is
        # free: about half the CPU per command of express (a write each), and the streams
        # pace better for it (docs/zenoh.md). As fast as possible: waiting for a slow
        # receiver.
        options = _options(stream)
        try:
            publisher = session.declare_publisher(
                transport.keys.robot_cmd_vel(stream.robot_id), encoding=JSON, **options
            )
        except zenoh.ZError:
            return None  # the session is closing
        prefix = attachment(KIND_CMD_VEL, transport.replica_id, request_id=stream.request_id)
        return _CommandChannel(publisher, prefix.decode())

    def command(self, stream: CommandStream, seq: int, t: float, v: float, w: float) -> None:
        channel = stream.channel
        if channel is None:
            return
        # The Twist as codec.encode(Twist) writes it, without a model per command.
        body = (
            f'{{"linear":{{"x":{v!r},"y":0.0,"z":0.0}},"angular":{{"x":0.0,"y":0.0,"z":{w!r}}}}}'
        ).encode()
        tag = f"{channel.prefix};seq={seq};t={round(t, 6)!r}".encode()
        quietly(channel.publisher.put, body, attachment=tag)

    def close_commands(self, stream: CommandStream) -> None:
        quietly(stream.channel.publisher.undeclare)

    def zero(self, robot_id: str, request_id: str | None = None) -> None:
        transport = self._transport
        fields = {} if request_id is None else {"request_id": request_id}
        tag = attachment(KIND_CMD_VEL, transport.replica_id, **fields)
        key = transport.keys.robot_cmd_vel(robot_id)
        transport._publish(key, KIND_CMD_VEL, codec.encode(Twist()), tag)


def _options(stream: CommandStream) -> dict[str, Any]:
    """Put options of a stream's messages: a lossless stream blocks, never drops."""
    return {"congestion_control": zenoh.CongestionControl.BLOCK} if stream.lossless else {}
