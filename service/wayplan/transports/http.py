"""HTTP transport: a FastAPI app that decodes a request, hands it to the engine on the
worker pool and encodes the reply. Nothing about planning lives here.

``create_app(settings)`` builds everything at start-up (no import-time app). Two pure
ASGI middlewares wrap the routes: the outer one gives every request an id, logs one
JSON line for it and turns any unexpected exception into a 500 INTERNAL reply; the
inner one reads the body under ``max_body_bytes``, before and after gzip
decompression, so nothing downstream ever holds more than the limit.
"""

from __future__ import annotations

import asyncio
import json
import logging
import re
import threading
import time
import uuid
import zlib
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Annotated, Any, TypeVar

import anyio
from fastapi import APIRouter, Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from pydantic.json_schema import models_json_schema
from starlette.datastructures import Headers, MutableHeaders
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from wayplan.engine import Engine
from wayplan.errors import Busy, ErrorCode, InvalidRequest, PayloadTooLarge, RequestError
from wayplan.models import (
    BuiltinMapInfo,
    ErrorReply,
    HealthReply,
    PlannerInfo,
    PlanRequest,
    PlanResult,
    ReadinessReply,
    ValidatePathRequest,
    ValidatePathResult,
)
from wayplan.settings import WayplanSettings
from wayplan.transports import codec
from wayplan.workers import WorkerPool

log = logging.getLogger("wayplan.http")
T = TypeVar("T")

REQUEST_ID = "X-Request-ID"
_CLIENT_ID = re.compile(r"[\x21-\x7e]{1,128}")  # printable ASCII, no spaces
# Bodies below this are gunzipped inline; larger ones in a thread, off the event loop.
_INLINE_GUNZIP_BYTES = 64 * 1024


class UnsupportedEncoding(InvalidRequest):
    http_status = 415


# ------------------------------------------------------------- middlewares


def _error_message(exc: Exception) -> tuple[int, list[tuple[bytes, bytes]], bytes]:
    status = exc.http_status if isinstance(exc, RequestError) else 500
    headers = [(b"content-type", b"application/json")]
    if isinstance(exc, Busy):
        headers.append((b"retry-after", str(_retry_after(exc)).encode()))
    return status, headers, codec.encode_json(codec.error_body(exc))


async def _send_error(send: Send, exc: Exception) -> None:
    status, headers, body = _error_message(exc)
    headers.append((b"content-length", str(len(body)).encode()))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


class RequestContextMiddleware:
    """Request id in and out, one structured log line per request, last-resort 500."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        given = Headers(scope=scope).get(REQUEST_ID)
        rid = given if given and _CLIENT_ID.fullmatch(given) else uuid.uuid4().hex
        fields: dict[str, Any] = {
            "request_id": rid,
            "method": scope["method"],
            "path": scope["path"],
        }
        state = scope.setdefault("state", {})
        state["request_id"], state["log_fields"] = rid, fields
        http_status: list[int] = []

        async def send_with_id(message: Message) -> None:
            if message["type"] == "http.response.start":
                http_status.append(message["status"])
                MutableHeaders(scope=message)[REQUEST_ID] = rid
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        except Exception:  # a bug, never client input: log it with its traceback
            log.exception("unhandled error in request %s", rid)
            fields["status"] = ErrorCode.INTERNAL.value
            if not http_status:
                await _send_error(send_with_id, RuntimeError())
        finally:
            fields["http_status"] = http_status[0] if http_status else None
            fields["total_ms"] = round((time.perf_counter() - started) * 1000.0, 3)
            line = dict(fields)  # a copy: a canceled job's worker may still be writing
            log.info(json.dumps(line), extra={"wayplan_fields": line})


class BodyLimitMiddleware:
    """Read the whole body under ``max_bytes``, raw and after gzip, then replay it."""

    def __init__(self, app: ASGIApp, *, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        try:
            body = await self._read(Headers(scope=scope), receive)
        except RequestError as exc:
            scope.get("state", {}).get("log_fields", {}).update(status=exc.code.value)
            await _send_error(send, exc)
            return
        if body is None:  # the client went away before sending its body
            return
        pending = [{"type": "http.request", "body": body, "more_body": False}]

        async def replay() -> Message:
            # The body once, then the real channel, which reports a disconnect.
            return pending.pop() if pending else await receive()

        headers = [
            (k, v) for k, v in scope["headers"] if k not in (b"content-encoding", b"content-length")
        ]
        headers.append((b"content-length", str(len(body)).encode()))
        await self.app({**scope, "headers": headers}, replay, send)

    async def _read(self, headers: Headers, receive: Receive) -> bytes | None:
        limit = self.max_bytes
        declared = headers.get("content-length", "")
        if declared.isdigit() and int(declared) > limit:
            raise _too_large(int(declared), limit)
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return None
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                raise _too_large(size, limit)
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        raw = b"".join(chunks)
        encoding = headers.get("content-encoding", "identity").strip().lower()
        if encoding in ("", "identity"):
            return raw
        if encoding != "gzip":
            raise UnsupportedEncoding(
                f"unsupported Content-Encoding {encoding!r}; send gzip or an uncompressed body",
                {"loc": ["header", "Content-Encoding"]},
            )
        if len(raw) <= _INLINE_GUNZIP_BYTES:
            return gunzip(raw, limit)
        return await anyio.to_thread.run_sync(gunzip, raw, limit)


def _too_large(size: int, limit: int, what: str = "request body") -> PayloadTooLarge:
    return PayloadTooLarge(
        f"the {what} exceeds the limit of {limit} bytes",
        {"max_body_bytes": limit, "received_at_least": size},
    )


def gunzip(raw: bytes, limit: int) -> bytes:
    """Decompress a gzip body (one or more members), stopping as soon as the output
    would pass ``limit`` bytes, so a zip bomb costs at most ``limit`` bytes of memory."""
    out = bytearray()
    data = raw
    while data:
        inflater = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
        try:
            out += inflater.decompress(data, limit - len(out) + 1)
        except zlib.error as exc:
            raise InvalidRequest(f"the body is not valid gzip ({exc})") from None
        if len(out) > limit:
            raise _too_large(len(out), limit, "decompressed request body")
        if not inflater.eof:
            raise InvalidRequest("the gzip body is truncated")
        data = inflater.unused_data
    return bytes(out)


# ------------------------------------------------------------ dependencies


# async: FastAPI runs plain ``def`` dependencies in a thread, a needless hop per request.
async def _engine(request: Request) -> Engine:
    return request.app.state.engine


async def _pool(request: Request) -> WorkerPool:
    return request.app.state.pool


async def _body(request: Request) -> bytes:
    return await request.body()


EngineDep = Annotated[Engine, Depends(_engine)]
PoolDep = Annotated[WorkerPool, Depends(_pool)]
RawBody = Annotated[bytes, Depends(_body)]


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


def _note(request: Request, **fields: Any) -> None:
    request.state.log_fields.update(fields)


def _json(body: bytes, status_code: int = 200, **kwargs: Any) -> Response:
    return Response(body, status_code=status_code, media_type="application/json", **kwargs)


def _retry_after(exc: Busy) -> int:
    details = exc.details if isinstance(exc.details, dict) else {}
    return max(1, int(details.get("retry_after_s", 1)))


# ------------------------------------------------------------------ routes

_ERRORS = {
    404: "INVALID_PLANNER (the message lists the valid planners) or MAP_NOT_FOUND",
    413: "PAYLOAD_TOO_LARGE (body over the limit, raw or decompressed) or MAP_TOO_LARGE",
    415: "INVALID_REQUEST: a Content-Encoding other than gzip",
    422: "INVALID_REQUEST (malformed JSON, wrong fields; details.loc points at the field) "
    "or INVALID_MAP",
    500: "INTERNAL: a bug in the service, never caused by the request",
    503: "BUSY: every worker and queue slot is taken; retry after Retry-After seconds",
}
_RETRY_AFTER = {
    "Retry-After": {
        "description": "seconds to wait before retrying",
        "schema": {"type": "integer", "minimum": 1},
    }
}


def _errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    return {
        code: {
            "model": ErrorReply,
            "description": _ERRORS[code],
            **({"headers": _RETRY_AFTER} if code == 503 else {}),
        }
        for code in (*codes, 500)
    }


_DEMO = {"kind": "builtin", "name": "demo"}
_GRID = {
    "kind": "occupancy_grid",
    "width": 4,
    "height": 3,
    "resolution": 0.5,
    "origin": {"x": 0.0, "y": 0.0, "yaw": 0.0},
    "data": [0, 0, 0, 0, 0, 100, 100, 0, 0, 0, 0, 0],
}
_EXAMPLES: dict[str, dict[str, Any]] = {
    "PlanRequest": {
        "demo": {
            "summary": "A* across the builtin demo warehouse, in metres",
            "value": {
                "map": _DEMO,
                "start": {"x": 0.5, "y": 0.5},
                "goal": {"x": 9.0, "y": 1.0, "yaw": 1.57},
                "planner": "astar",
                "robot": {"radius": 0.1},
                "deadline_ms": 1000,
            },
        },
        "grid": {
            "summary": "Dijkstra on a 4 x 3 OccupancyGrid, by cell",
            "value": {
                "map": _GRID,
                "start": {"cell": [0, 0]},
                "goal": {"cell": [3, 2]},
                "planner": "dijkstra",
                "options": {"connectivity": 4},
            },
        },
    },
    "ValidatePathRequest": {
        "cells": {
            "summary": "Is a cell path on the demo map still free?",
            "value": {"map": _DEMO, "cells": [[10, 10], [11, 11], [12, 12]]},
        },
    },
}


def _json_body(model: type) -> dict[str, Any]:
    """The request body as OpenAPI sees it; the route reads the raw bytes itself."""
    name = model.__name__
    content = {"schema": {"$ref": f"#/components/schemas/{name}"}, "examples": _EXAMPLES[name]}
    return {"requestBody": {"required": True, "content": {"application/json": content}}}


plan_router = APIRouter(prefix="/v1", tags=["plan"])


@plan_router.post(
    "/plan",
    response_model=PlanResult,
    openapi_extra=_json_body(PlanRequest),
    responses=_errors(404, 413, 415, 422, 503),
)
async def plan(request: Request, raw: RawBody, engine: EngineDep, pool: PoolDep) -> Response:
    """Plan a path. Every planning outcome (SUCCEEDED, NO_VALID_PATH, TIMEOUT, ...) is a 200
    whose ``status`` says which; a request that cannot be run is a 4xx/503 error reply.
    The body may be sent with ``Content-Encoding: gzip``; its decompressed size counts
    against the body limit."""
    rid, noted = request.state.request_id, request.state.log_fields

    def job(cancel: threading.Event) -> bytes:
        # Decoding and encoding run here too: a large map or result never stalls the loop.
        req = codec.decode(PlanRequest, raw)
        if req.request_id is None:
            req = req.model_copy(update={"request_id": rid})
        noted.update(planner=req.planner, map_kind=req.map.kind, map_cells=_cells(req.map))
        result = engine.plan(req, cancel=cancel)
        noted.update(status=result.status.value, planning_time_ms=round(result.planning_time_ms, 3))
        return codec.encode(result)

    return _json(await run_job(request, pool, job))


planners_router = APIRouter(prefix="/v1", tags=["planners"])


@planners_router.get("/planners", response_model=list[PlannerInfo], responses=_errors())
async def list_planners(engine: EngineDep) -> list[PlannerInfo]:
    """Every registered planner: name, description, map kinds and its options' JSON Schema."""
    return engine.planners()


paths_router = APIRouter(prefix="/v1", tags=["paths"])


@paths_router.post(
    "/validate-path",
    response_model=ValidatePathResult,
    openapi_extra=_json_body(ValidatePathRequest),
    responses=_errors(404, 413, 415, 422, 503),
)
async def validate_path(
    request: Request, raw: RawBody, engine: EngineDep, pool: PoolDep
) -> Response:
    """Check a path (poses or cells) against a map, like Nav2's IsPathValid. The body may
    be sent with ``Content-Encoding: gzip``, as for ``/v1/plan``."""
    noted = request.state.log_fields

    def job(_: threading.Event) -> bytes:
        req = codec.decode(ValidatePathRequest, raw)
        noted.update(map_kind=req.map.kind, map_cells=_cells(req.map))
        result = engine.validate_path(req)
        noted.update(status="VALID" if result.valid else "INVALID")
        return codec.encode(result)

    return _json(await run_job(request, pool, job))


maps_router = APIRouter(prefix="/v1", tags=["maps"])


@maps_router.get("/maps", response_model=list[BuiltinMapInfo], responses=_errors())
async def list_maps(engine: EngineDep) -> list[BuiltinMapInfo]:
    """The builtin maps, usable as ``{"kind": "builtin", "name": ...}``."""
    return await asyncio.to_thread(engine.builtin_maps)  # generates each map once


health_router = APIRouter(tags=["health"])


@health_router.get("/healthz", response_model=HealthReply, responses=_errors())
async def healthz() -> HealthReply:
    """The process is alive."""
    return HealthReply()


@health_router.get(
    "/readyz",
    response_model=ReadinessReply,
    responses={503: {"model": ReadinessReply, "description": "not ready yet"}, **_errors()},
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


ROUTERS = (plan_router, planners_router, paths_router, maps_router, health_router)


def _cells(spec: Any) -> int | None:
    """The map size the request declares, for the log line (None when only decoding tells)."""
    if hasattr(spec, "width") and hasattr(spec, "height"):
        return spec.width * spec.height
    if spec.kind == "graph":
        return len(spec.nodes)
    return None


# --------------------------------------------------------- error handlers


async def _request_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestError)
    if isinstance(getattr(request.state, "log_fields", None), dict):
        _note(request, status=exc.code.value, error=exc.message[:200])
    status, headers, body = _error_message(exc)
    extra = {k.decode(): v.decode() for k, v in headers if k != b"content-type"}
    return _json(body, status, headers=extra)


async def _validation_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestValidationError)
    details = [
        {"loc": list(err.get("loc", ())), "msg": err.get("msg", ""), "type": err.get("type", "")}
        for err in exc.errors()
    ]
    return await _request_error(request, InvalidRequest("invalid request", details))


async def _http_error(request: Request, exc: Exception) -> Response:
    """Starlette's own errors (no such route, wrong method) in the same error shape."""
    assert isinstance(exc, StarletteHTTPException)
    error = InvalidRequest(exc.detail if isinstance(exc.detail, str) else "invalid request")
    response = await _request_error(request, error)
    response.status_code = exc.status_code
    response.headers.update(exc.headers or {})
    return response


# -------------------------------------------------------------------- app


def _openapi(app: FastAPI) -> Callable[[], dict[str, Any]]:
    """FastAPI's document plus the request models (the routes read raw bodies) and the
    request-id header of every operation. ``Content-Encoding: gzip`` is described in the
    POST operations' text rather than as a parameter: it changes how the body is sent,
    not what it says."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        doc = FastAPI.openapi(app)  # caches the same dict in app.openapi_schema
        _, top = models_json_schema(
            [(PlanRequest, "validation"), (ValidatePathRequest, "validation")],
            ref_template="#/components/schemas/{model}",
        )
        schemas = doc.setdefault("components", {}).setdefault("schemas", {})
        for name, schema in top["$defs"].items():
            schemas.setdefault(name, schema)
        id_header = {
            "schema": {"type": "string"},
            "description": "the client's request id if it sent 1-128 printable ASCII "
            "characters, otherwise a generated uuid4 hex",
        }
        for item in doc["paths"].values():
            for operation in item.values():
                params = operation.setdefault("parameters", [])
                params.append(
                    {
                        "name": REQUEST_ID,
                        "in": "header",
                        "required": False,
                        "schema": {"type": "string"},
                        "description": "echoed in the reply; generated if absent",
                    }
                )
                for reply in operation["responses"].values():
                    reply.setdefault("headers", {})[REQUEST_ID] = id_header
        return doc

    return openapi


def create_app(settings: WayplanSettings, *, engine: Engine | None = None) -> FastAPI:
    """The HTTP app. Its lifespan owns the worker pool, the kernel warm-up and, when
    ``settings.zenoh_enabled``, the Zenoh transport sharing the same engine and pool."""
    engine = engine if engine is not None else Engine(settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        state = app.state
        state.pool = WorkerPool(settings.workers, settings.queue_length)
        warmup = asyncio.create_task(_warm_up(engine, state.warm))
        try:
            if settings.zenoh_enabled:
                from wayplan.transports.zenoh import ZenohTransport

                state.zenoh = ZenohTransport(settings, engine, state.pool)
                await asyncio.to_thread(state.zenoh.start)
            yield
        finally:
            if state.zenoh is not None:
                await asyncio.to_thread(state.zenoh.close, grace_s=settings.shutdown_grace_s)
            warmup.cancel()
            state.pool.shutdown(wait=False)

    app = FastAPI(
        title="Wayplan",
        version="0.1.0",
        summary="Stateless path planning for mobile robots",
        lifespan=lifespan,
        generate_unique_id_function=lambda route: route.name,
        separate_input_output_schemas=False,
    )
    app.state.settings, app.state.engine = settings, engine
    app.state.pool, app.state.zenoh, app.state.warm = None, None, threading.Event()
    for router in ROUTERS:
        app.include_router(router)
    app.add_exception_handler(RequestError, _request_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    app.add_middleware(RequestContextMiddleware)  # added last = outermost
    app.openapi = _openapi(app)  # type: ignore[method-assign]
    return app


async def _warm_up(engine: Engine, done: threading.Event) -> None:
    started = time.perf_counter()
    try:
        await asyncio.to_thread(engine.warmup)
    except Exception:
        log.exception("kernel warm-up failed; /readyz stays false")
        return
    done.set()
    log.info("kernels ready in %.0f ms", (time.perf_counter() - started) * 1000.0)
