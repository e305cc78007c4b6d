"""Process lifecycle: settings -> engine, worker pool, Zenoh session, HTTP server.

One process serves both transports with one engine and one pool. The Zenoh
session opens after start-up (never before a fork) and closes at shutdown.
"""

from __future__ import annotations

import logging

from wayplan.engine import Engine
from wayplan.settings import WayplanSettings
from wayplan.workers import WorkerPool

log = logging.getLogger("wayplan")


def serve(settings: WayplanSettings) -> None:
    import uvicorn

    from wayplan.transports.http import create_app

    logging.basicConfig(level=settings.log_level, format="%(asctime)s %(levelname)s %(message)s")
    engine = Engine(settings)
    app = create_app(settings, engine=engine)
    uvicorn.run(app, host=settings.host, port=settings.port, log_level="warning",
                lifespan="on")


__all__ = ["Engine", "WayplanSettings", "WorkerPool", "serve"]
