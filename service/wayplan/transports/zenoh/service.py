"""Zenoh only, without HTTP: ``wayplan serve --no-http``."""

from __future__ import annotations

import logging
import signal

import zenoh

from wayplan.engine import Engine
from wayplan.logs import configure_logging
from wayplan.settings import WayplanSettings
from wayplan.transports.zenoh.transport import ZenohTransport
from wayplan.workers import WorkerPool, freeze_warm_objects

log = logging.getLogger("wayplan")


def run_zenoh_service(settings: WayplanSettings) -> None:
    """Serve Zenoh only (``wayplan serve --no-http``) until SIGTERM or SIGINT."""
    configure_logging(settings)
    zenoh.try_init_log_from_env()
    # The signals are blocked in every thread (threads inherit the mask, so this comes
    # before any starts) and taken synchronously by sigwait: a Python handler calling
    # Event.set() could deadlock on the lock the main thread holds inside Event.wait().
    stopping = {signal.SIGTERM, signal.SIGINT}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, stopping)
    try:
        engine = Engine(settings)
        engine.warmup()  # compile or load every kernel before the token says "alive"
        freeze_warm_objects()
        with WorkerPool.for_plans(settings) as pool:
            transport = ZenohTransport(settings, engine, pool)
            transport.start()
            try:
                received = signal.Signals(signal.sigwait(stopping)).name
            finally:
                transport.close(grace_s=settings.shutdown_grace_s)
        log.info("wayplan stopped on %s: zenoh replica %s closed", received, settings.replica_id)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
