"""The HTTP app: ``create_app(settings)`` builds everything at start-up (no import-time
app) and its lifespan owns the worker pool, the kernel warm-up and, when enabled, the
Zenoh transport."""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi_offline import FastAPIOffline

from wayplan import __version__
from wayplan.engine import Engine
from wayplan.settings import WayplanSettings
from wayplan.transports.http.events import OpenStreams
from wayplan.transports.http.middleware import (
    ERROR_HANDLERS,
    BodyBudget,
    BodyLimitMiddleware,
    RequestContextMiddleware,
)
from wayplan.transports.http.openapi import custom_openapi
from wayplan.transports.http.routes import ROUTERS
from wayplan.workers import WorkerPool, freeze_warm_objects

log = logging.getLogger("wayplan.http")


def create_app(
    settings: WayplanSettings, *, engine: Engine | None = None, freeze_after_warm_up: bool = False
) -> FastAPI:
    """The HTTP app. Its lifespan owns the worker pool, the kernel warm-up and, when
    ``settings.zenoh_enabled``, the Zenoh transport sharing the same engine and pool.
    ``freeze_after_warm_up``: the process serves this app alone (``wayplan serve``), so
    what the warm-up leaves alive is frozen out of the cycle collector's reach."""
    engine = engine if engine is not None else Engine(settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        state = app.state
        state.pool = WorkerPool.for_plans(settings)
        state.step_pool = WorkerPool.for_steps(settings)
        _start_warm_up(engine, state.warm, freeze=freeze_after_warm_up)
        try:
            if settings.zenoh_enabled:
                from wayplan.transports.zenoh import ZenohTransport

                state.zenoh = ZenohTransport(settings, engine, state.pool, state.step_pool)
                await asyncio.to_thread(state.zenoh.start)
            yield
        finally:
            if state.zenoh is not None:
                await asyncio.to_thread(state.zenoh.close, grace_s=settings.shutdown_grace_s)
            state.pool.shutdown(wait=False)
            state.step_pool.shutdown(wait=False)

    # FastAPIOffline: /docs and /redoc load their scripts and styles from the installed
    # fastapi-offline package, not a CDN, so the page works on an offline robot network.
    app = FastAPIOffline(
        title="Wayplan",
        version=__version__,
        summary="Stateless path planning for mobile robots",
        lifespan=lifespan,
        generate_unique_id_function=lambda route: route.name,
        separate_input_output_schemas=False,
        # No validator badge: it would send the document to validator.swagger.io.
        swagger_ui_parameters={"validatorUrl": None},
    )
    app.state.settings, app.state.engine = settings, engine
    app.state.pool, app.state.step_pool = None, None
    app.state.zenoh, app.state.warm = None, threading.Event()
    app.state.streams = OpenStreams()
    for router in ROUTERS:
        app.include_router(router)
    for exc_class, handler in ERROR_HANDLERS.items():
        app.add_exception_handler(exc_class, handler)
    app.add_middleware(
        BodyLimitMiddleware,
        max_bytes=settings.max_body_bytes,
        budget=BodyBudget(settings.max_inflight_body_bytes),
    )
    app.add_middleware(RequestContextMiddleware)  # added last = outermost
    app.openapi = custom_openapi(app)  # type: ignore[method-assign]
    return app


def _start_warm_up(engine: Engine, done: threading.Event, *, freeze: bool) -> None:
    """Compile or load every kernel in a daemon thread, setting ``done`` when it is over:
    a stop (Ctrl-C) during a long first compile then ends the process at once instead
    of waiting for the compiler, as an executor thread would make it."""

    def run() -> None:
        started = time.perf_counter()
        try:
            engine.warmup()
        except Exception:
            log.exception("kernel warm-up failed; /readyz stays false")
            return
        if freeze:
            freeze_warm_objects()
        done.set()
        log.info("kernels ready in %.0f ms", (time.perf_counter() - started) * 1000.0)

    threading.Thread(target=run, name="wayplan-warmup", daemon=True).start()
