"""The HTTP routes: decode the body, run the engine on the worker pool, encode the reply.

Nothing about planning lives here, and nothing about HTTP plumbing either: the
middlewares and error handlers are in :mod:`.middleware`, the OpenAPI extras in
:mod:`.openapi`, the app and its lifespan in :mod:`.app`.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from typing import Annotated, TypeVar

from fastapi import APIRouter, Depends, Request
from fastapi.responses import RedirectResponse, Response

from wayplan import __version__
from wayplan.engine import Engine
from wayplan.models import (
    AvoiderInfo,
    BuiltinMapInfo,
    HealthReply,
    PlannerInfo,
    PlanRequest,
    PlanResult,
    ReadinessReply,
    ServiceStatus,
    StepRequest,
    StepResult,
    ValidatePathRequest,
    ValidatePathResult,
    VersionReply,
)
from wayplan.transports import codec, streams
from wayplan.transports.http import events, picture
from wayplan.transports.http.openapi import error_responses, json_body
from wayplan.workers import WorkerPool

T = TypeVar("T")

# ------------------------------------------------------------ dependencies


# async: FastAPI runs plain ``def`` dependencies in a thread, a needless hop per request.
async def _engine(request: Request) -> Engine:
    return request.app.state.engine


async def _pool(request: Request) -> WorkerPool:
    return request.app.state.pool


async def _step_pool(request: Request) -> WorkerPool:
    return request.app.state.step_pool


async def _body(request: Request) -> bytes | bytearray:
    # BodyLimitMiddleware replays the whole body as one message: taken as it comes, since
    # Starlette's request.body() joins it with a closing b"", a copy of a 12 MB body on
    # the event loop.
    message = await request.receive()
    return message.get("body", b"") if message["type"] == "http.request" else b""


EngineDep = Annotated[Engine, Depends(_engine)]
PoolDep = Annotated[WorkerPool, Depends(_pool)]
StepPoolDep = Annotated[WorkerPool, Depends(_step_pool)]
RawBody = Annotated[bytes | bytearray, Depends(_body)]


async def run_job(request: Request, pool: WorkerPool, job: Callable[[threading.Event], T]) -> T:
    """Run ``job(cancel)`` on the pool (Busy at once when full); set ``cancel`` if the
    client disconnects or the request is cancelled, so the search stops at its next slice."""
    cancel = threading.Event()
    future = asyncio.wrap_future(pool.submit(job, cancel))

    async def watch_disconnect() -> None:
        while (await request.receive())["type"] != "http.disconnect":
            pass
        cancel.set()

    watcher = asyncio.create_task(watch_disconnect())
    try:
        return await future
    finally:
        if not future.done():  # this task was cancelled (shutdown)
            cancel.set()
        watcher.cancel()


def _json(body: bytes | memoryview, status_code: int = 200) -> Response:
    # A memoryview goes out as it is; bytes too, but asyncio's transport slices off
    # what the first send took, which for bytes copies the rest: a view's slice does not.
    return Response(memoryview(body), status_code=status_code, media_type="application/json")


# ------------------------------------------------------------------ routes

plan_router = APIRouter(prefix="/v1", tags=["plan"])


@plan_router.post(
    "/plan",
    response_model=PlanResult,
    openapi_extra=json_body(PlanRequest),
    responses={200: picture.OPENAPI_200, **error_responses(404, 413, 415, 422, 503)},
)
async def plan(request: Request, raw: RawBody, engine: EngineDep, pool: PoolDep) -> Response:
    """Plan a path. Every planning outcome (SUCCEEDED, NO_VALID_PATH, TIMEOUT, ...) is a 200
    whose ``status`` says which; a request that cannot be run is a 4xx/503 error reply.
    The body may be sent with ``Content-Encoding: gzip``; its decompressed size counts
    against the body limit. With ``Accept: image/png`` the reply is the plan's picture,
    the status, cost and length in ``X-Wayplan-*`` headers."""
    rid, noted = request.state.request_id, request.state.log_fields
    png = picture.wants_png(request.headers.get("accept"))

    def job(cancel: threading.Event) -> bytes | memoryview | Response:
        # Decoding and encoding run here too: a large map or result never stalls the loop.
        req = codec.decode(PlanRequest, raw)
        if req.request_id is None:
            req = req.model_copy(update={"request_id": rid})
        noted["planner"] = req.planner
        if png:  # the picture needs the grid and output the result was made from
            outcome = engine.plan_outcome(req, cancel=cancel, notes=noted)
            result = outcome.result
        else:
            result = engine.plan(req, cancel=cancel, notes=noted)
        noted.update(status=result.status.value, planning_time_ms=round(result.planning_time_ms, 3))
        return picture.png_reply(outcome) if png else codec.encode_body(result)

    reply = await run_job(request, pool, job)
    return reply if isinstance(reply, Response) else _json(reply)


@plan_router.post(
    "/plan/stream",
    response_class=events.EventStreamResponse,
    status_code=200,
    openapi_extra=json_body(PlanRequest),
    responses={200: events.OPENAPI_200, **error_responses(404, 406, 413, 415, 422, 503)},
)
async def plan_stream(
    request: Request, raw: RawBody, engine: EngineDep, pool: PoolDep
) -> events.EventStreamResponse:
    """Plan and stream it as it goes: Server-Sent Events (``Accept: text/event-stream``)
    or NDJSON (``Accept: application/x-ndjson``); any other Accept is 406. The events:
    ``accepted``, ``progress`` (at most every 100 ms), ``path`` (the PlanResult, whatever
    its status, without ``commands.commands``), one ``command`` per control tick when
    the request asks for ``commands`` and the plan SUCCEEDED (paced at ``rate_hz`` with
    ``commands.realtime``), then ``done``; or ``error`` in place of what would follow.
    A request that fails before ``accepted`` (malformed, unknown planner, bad options,
    BUSY) gets a plain error reply instead of a stream. Closing the connection cancels
    the search and the pacing; pacing holds no plan worker."""
    media = events.stream_format(request.headers.get("accept"))
    state = request.app.state
    stream = streams.plan_events(
        raw,
        engine=engine,
        pool=pool,
        replica=state.settings.replica_id,
        request_id=request.state.request_id,
        cancel=threading.Event(),
        notes=request.state.log_fields,
    )
    return events.EventStreamResponse(stream, media, state.streams)


planners_router = APIRouter(prefix="/v1", tags=["planners"])


@planners_router.get("/planners", response_model=list[PlannerInfo], responses=error_responses())
async def list_planners(engine: EngineDep) -> list[PlannerInfo]:
    """Every registered planner: name, description, map kinds and its options' JSON Schema."""
    return engine.planners()


paths_router = APIRouter(prefix="/v1", tags=["paths"])


@paths_router.post(
    "/validate-path",
    response_model=ValidatePathResult,
    openapi_extra=json_body(ValidatePathRequest),
    responses=error_responses(404, 413, 415, 422, 503),
)
async def validate_path(
    request: Request, raw: RawBody, engine: EngineDep, pool: PoolDep
) -> Response:
    """Check a path (poses or cells) against a map, like Nav2's IsPathValid. The body may
    be sent with ``Content-Encoding: gzip``, as for ``/v1/plan``."""
    noted = request.state.log_fields

    def job(_: threading.Event) -> bytes:
        req = codec.decode(ValidatePathRequest, raw)
        result = engine.validate_path(req, notes=noted)
        noted.update(status="VALID" if result.valid else "INVALID")
        return codec.encode(result)

    return _json(await run_job(request, pool, job))


step_router = APIRouter(prefix="/v1", tags=["step"])


@step_router.post(
    "/step",
    response_model=StepResult,
    openapi_extra=json_body(StepRequest),
    responses=error_responses(404, 413, 415, 422, 503),
)
async def step(request: Request, raw: RawBody, engine: EngineDep, pool: StepPoolDep) -> Response:
    """One control step of an online avoider: pose, goal and LaserScan in, one Twist out.
    Send the reply's ``state`` back unchanged with the next step; the service keeps
    nothing between steps. Steps run on their own pool, so plans never delay them."""
    noted = request.state.log_fields

    def job(_: threading.Event) -> bytes:
        req = codec.decode(StepRequest, raw)
        noted["avoider"] = req.avoider
        result = engine.step(req)
        noted.update(status=result.status.value, step_time_ms=round(result.step_time_ms, 3))
        return codec.encode(result)

    return _json(await run_job(request, pool, job))


@step_router.get("/avoiders", response_model=list[AvoiderInfo], responses=error_responses())
async def list_avoiders(engine: EngineDep) -> list[AvoiderInfo]:
    """Every registered online avoider: name, description, modes and its options' schema."""
    return engine.avoiders()


maps_router = APIRouter(prefix="/v1", tags=["maps"])


@maps_router.get("/maps", response_model=list[BuiltinMapInfo], responses=error_responses())
async def list_maps(engine: EngineDep) -> list[BuiltinMapInfo]:
    """The builtin maps, usable as ``{"kind": "builtin", "name": ...}``."""
    return await asyncio.to_thread(engine.builtin_maps)  # generates each map once


health_router = APIRouter(tags=["health"])


@health_router.get("/healthz", response_model=HealthReply, responses=error_responses())
async def healthz() -> HealthReply:
    """The process is alive."""
    return HealthReply()


@health_router.get(
    "/readyz",
    response_model=ReadinessReply,
    responses={503: {"model": ReadinessReply, "description": "not ready yet"}, **error_responses()},
)
async def readyz(request: Request) -> Response:
    """Ready once the kernels are compiled and, when enabled, Zenoh is up."""
    state = request.app.state
    if not state.settings.zenoh_enabled:
        zenoh = "disabled"
    else:
        zenoh = "up" if state.zenoh is not None and state.zenoh.is_up else "down"
    kernels = state.warm.is_set()
    reply = ReadinessReply(ready=kernels and zenoh != "down", kernels=kernels, zenoh=zenoh)
    return _json(codec.encode(reply), 200 if reply.ready else 503)


@health_router.get("/version", response_model=VersionReply, responses=error_responses())
async def version(request: Request, engine: EngineDep) -> VersionReply:
    """The package version and, per kernel, whether the numba cache holds it and whether
    this process loaded it from there or compiled it."""
    kernels = await asyncio.to_thread(engine.kernel_states)  # imports the kernel modules
    ready = request.app.state.warm.is_set()
    return VersionReply(version=__version__, kernels_ready=ready, kernels=kernels)


@health_router.get("/v1/status", response_model=ServiceStatus, responses=error_responses())
async def status(request: Request) -> ServiceStatus:
    """The work in flight now: plans and steps admitted to their worker pools (from
    every transport) and the HTTP plan streams open."""
    state = request.app.state
    return ServiceStatus(
        plans_in_flight=state.pool.in_flight,
        plan_capacity=state.pool.capacity,
        steps_in_flight=state.step_pool.in_flight,
        streams_open=state.streams.count,
    )


@health_router.get("/", include_in_schema=False)
async def root() -> RedirectResponse:
    """The interactive API page."""
    return RedirectResponse("/docs")


ROUTERS = (plan_router, planners_router, paths_router, step_router, maps_router, health_router)
