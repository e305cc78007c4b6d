"""Process lifecycle: settings -> engine, worker pool, Zenoh session, HTTP server.

One process serves both transports with one engine and one pool. The app's
lifespan (``wayplan.transports.http.create_app``) creates the pool, warms the
kernels and opens the Zenoh session after start-up (never before a fork); on
SIGTERM/SIGINT uvicorn stops accepting, waits up to ``shutdown_grace_s`` for
in-flight requests, and the lifespan then closes Zenoh and the pool.

:class:`BackgroundServer` runs the same app in a thread on 127.0.0.1 and a free
port, for tests and benchmarks.
"""

from __future__ import annotations

import errno
import logging
import signal
import socket
import threading
import time
from types import FrameType, TracebackType
from typing import Any

from wayplan.engine import Engine
from wayplan.logs import configure_logging
from wayplan.settings import WayplanSettings
from wayplan.workers import WorkerPool

log = logging.getLogger("wayplan")


def _config(
    settings: WayplanSettings, engine: Engine | None, *, freeze: bool = False, **overrides: object
):
    import uvicorn

    from wayplan.transports.http import create_app

    engine = engine if engine is not None else Engine(settings)
    app = create_app(settings, engine=engine, freeze_after_warm_up=freeze)
    options: dict[str, object] = {
        "host": settings.host,
        "port": settings.port,
        "lifespan": "on",
        "access_log": False,  # the app logs one structured line per request itself
        "log_level": "warning",
        "log_config": None,  # keep the process's logging configuration
        "timeout_graceful_shutdown": settings.shutdown_grace_s,
        "limit_concurrency": settings.max_connections,
        **overrides,
    }
    return uvicorn.Config(app, **options)


class PortUnavailable(Exception):
    """A port the service is configured to listen on cannot be taken (one line of text)."""


def listen_socket(host: str, port: int, what: str) -> socket.socket:
    """A TCP socket bound to ``host:port``, as uvicorn would bind it (SO_REUSEADDR).

    The protocol is given explicitly: asyncio sets TCP_NODELAY only on connections whose
    socket says IPPROTO_TCP, and without it a reply written as headers then body waits
    for the client's delayed ACK (about 40 ms on Linux) on a kept-alive connection."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise PortUnavailable(f"{what} port {port} on {host} is already in use") from None
        reason = exc.strerror or str(exc)
        raise PortUnavailable(f"cannot listen on {host}:{port} for {what}: {reason}") from None
    return sock


def _tcp_address(endpoint: str) -> tuple[str, int] | None:
    """``tcp/127.0.0.1:7447`` (or ``tcp/[::1]:7447#...``) -> host and port; None otherwise."""
    protocol, _, address = endpoint.partition("/")
    host, sep, port = address.split("#", 1)[0].split("?", 1)[0].rpartition(":")
    if protocol != "tcp" or not sep or not port.isdigit():
        return None
    return host.strip("[]"), int(port)


def check_zenoh_ports(settings: WayplanSettings) -> None:
    """Raise PortUnavailable if a Zenoh TCP listen endpoint's port is taken: Zenoh opens
    its session after start-up, and would otherwise fail after "serving on"."""
    if settings.zenoh_mode == "client":  # a client never listens
        return
    for endpoint in settings.zenoh_listen:
        address = _tcp_address(endpoint)
        if address is not None:
            listen_socket(*address, "Zenoh").close()


def serve(settings: WayplanSettings) -> None:
    """Run the service in the foreground until SIGINT/SIGTERM, then log one line.

    Raises PortUnavailable, before anything is served, if the HTTP port or a Zenoh
    listen port is taken.
    """
    import uvicorn

    configure_logging(settings)
    sock = listen_socket(settings.host, settings.port, "HTTP")
    try:
        if settings.zenoh_enabled:
            check_zenoh_ports(settings)
        log.info(
            "wayplan serving on http://%s:%d (zenoh %s)",
            settings.host,
            sock.getsockname()[1],
            "on" if settings.zenoh_enabled else "off",
        )
        server = uvicorn.Server(_config(settings, None, freeze=True))
        stopped_by = _run_until_signal(server, sock)
    finally:
        sock.close()
    log.info("wayplan stopped on %s", stopped_by)


def _run_until_signal(server: Any, sock: socket.socket) -> str:  # a uvicorn.Server
    """Run uvicorn and return the signal that stopped it. uvicorn shuts down gracefully on
    SIGINT/SIGTERM and then raises the signal again for the previous handler; with
    Python's own that is a KeyboardInterrupt traceback, so note the signal here instead."""
    received: list[str] = []

    def note(sig: int, _frame: FrameType | None) -> None:
        received.append(signal.Signals(sig).name)

    previous = {sig: signal.signal(sig, note) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        server.run(sockets=[sock])
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return received[0] if received else "shutdown"


class BackgroundServer:
    """The service on 127.0.0.1 and an OS-chosen free port, in a daemon thread.

    ``with BackgroundServer(settings) as server: httpx.get(server.url + "/healthz")``;
    leaving the block stops it. ``ready=True`` also waits for ``/readyz`` conditions
    (kernels compiled). Compiling from a cold numba cache is a minute's work on two cores,
    not a hang, so it has its own, longer deadline.
    """

    def __init__(
        self,
        settings: WayplanSettings,
        *,
        engine: Engine | None = None,
        ready: bool = True,
        timeout_s: float = 60.0,
        warm_up_timeout_s: float = 600.0,
    ) -> None:
        import uvicorn

        self._server = uvicorn.Server(_config(settings, engine, host="127.0.0.1", port=0))
        self._thread = threading.Thread(target=self._server.run, name="wayplan-http", daemon=True)
        self._ready, self._timeout_s, self._warm_up_timeout_s = ready, timeout_s, warm_up_timeout_s
        self.app = self._server.config.app
        self.url = ""

    def __enter__(self) -> BackgroundServer:
        self._thread.start()
        deadline = time.monotonic() + self._timeout_s
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the wayplan test server did not start")
            time.sleep(0.01)
        port = self._server.servers[0].sockets[0].getsockname()[1]
        self.url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + self._warm_up_timeout_s
        while self._ready and not self.app.state.warm.is_set():
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the wayplan kernels did not warm up in time")
            time.sleep(0.01)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._server.should_exit = True
        self._thread.join(timeout=self._timeout_s)


__all__ = [
    "BackgroundServer",
    "Engine",
    "PortUnavailable",
    "WayplanSettings",
    "WorkerPool",
    "check_zenoh_ports",
    "serve",
]
