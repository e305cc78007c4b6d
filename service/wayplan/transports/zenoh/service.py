"""Zenoh only, without HTTP: ``wayplan serve --no-http``."""

from __future__ import annotations

import logging
import os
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
    # A signal is noted by writing its number to a pipe (Python's C-level handler
    # does, from whichever thread the kernel picked: an OpenBLAS thread started at
    # import may take it), and the main thread waits on the pipe. No lock is taken in
    # a handler: one calling Event.set() could deadlock with the main thread inside
    # Event.wait().
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    previous_fd = signal.set_wakeup_fd(wake_w, warn_on_full_buffer=False)
    stopping = (signal.SIGTERM, signal.SIGINT)
    previous = {sig: signal.signal(sig, _note) for sig in stopping}
    try:
        engine = Engine(settings)
        engine.warmup()  # compile or load every kernel before the token says "alive"
        freeze_warm_objects()
        with WorkerPool.for_plans(settings) as pool:
            transport = ZenohTransport(settings, engine, pool)
            transport.start()
            try:
                received = _wait_for_signal(wake_r, stopping)
            finally:
                transport.close(grace_s=settings.shutdown_grace_s)
        log.info("wayplan stopped on %s: zenoh replica %s closed", received, settings.replica_id)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        signal.set_wakeup_fd(previous_fd)
        os.close(wake_r)
        os.close(wake_w)


def _note(_sig: int, _frame: object) -> None:
    """The Python-level handler: the pipe has the signal already."""


def _wait_for_signal(wake_r: int, stopping: tuple[signal.Signals, ...]) -> str:
    """Block until one of ``stopping`` arrives (its number comes through the pipe);
    returns its name. A signal that arrived before the wait is in the pipe already."""
    while True:
        for number in os.read(wake_r, 64):
            if number in stopping:
                return signal.Signals(number).name
