"""Zenoh transport: queryables, streamed plan replies, robot channels, a liveliness token.

- :mod:`.transport`: ``ZenohTransport``, the session and its handlers (decode → engine
  on the pool → reply), nothing else;
- :mod:`.command_streams`: robot command streams (supersede, stop, heartbeat) and the
  scheduler thread that paces their ``cmd_vel``, holding no plan worker;
- :mod:`.jobs`: the work in flight, its admission to the pool and its shutdown;
- :mod:`.payloads`, :mod:`.logs`: payload encodings, log lines, calls that may fail;
- :mod:`.config`: the ``zenoh.Config`` built from the settings;
- :mod:`.replicas`: the live replica set, from liveliness tokens (service and client);
- :mod:`.protocol`: keys, attachment, stream models, robot-channel owner (no ``zenoh``
  import: the client library uses it too);
- :mod:`.service`: ``run_zenoh_service``, Zenoh without HTTP.

``ZenohTransport`` and ``run_zenoh_service`` are imported on first use, so importing
:mod:`.protocol` (as ``wayplan_client`` does) never loads Zenoh or the engine.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from wayplan.transports.zenoh.service import run_zenoh_service
    from wayplan.transports.zenoh.transport import ZenohTransport

_LAZY = {
    "ZenohTransport": "wayplan.transports.zenoh.transport",
    "run_zenoh_service": "wayplan.transports.zenoh.service",
}

__all__ = ["ZenohTransport", "run_zenoh_service"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
