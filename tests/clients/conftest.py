"""Fixtures for the client tests: a real HTTP server and a real Zenoh replica, in-process."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from transports.zenoh_harness import InProcessReplica, replica_settings

from wayplan.engine import Engine
from wayplan.server import BackgroundServer
from wayplan.settings import WayplanSettings

MiB = 1024 * 1024


@pytest.fixture(scope="session")
def http_server() -> Iterator[BackgroundServer]:
    settings = WayplanSettings(
        zenoh_enabled=False, workers=2, queue_length=16, max_body_bytes=16 * MiB
    )
    with BackgroundServer(settings) as server:
        yield server


@pytest.fixture(scope="session")
def reference_engine() -> Engine:
    return Engine(WayplanSettings(zenoh_enabled=False))


@pytest.fixture(scope="module")
def zenoh_replica() -> Iterator[InProcessReplica]:
    with InProcessReplica(replica_settings("zc", max_body_bytes=16 * MiB)) as replica:
        replica.engine.warmup()
        yield replica
