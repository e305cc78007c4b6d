"""Wayplan clients: ``HttpClient`` / ``AsyncHttpClient`` (httpx) and ``ZenohClient``.

All three have ``plan(...)``, ``validate_path(...)`` and ``planners()``, return the
service's own result models and raise :class:`WayplanError` for an error reply::

    from wayplan_client import ZenohClient

    with ZenohClient("tcp/127.0.0.1:7447") as client:
        result = client.plan(map={"kind": "builtin", "name": "demo"},
                             start={"x": 0.5, "y": 0.5}, goal={"x": 9.0, "y": 1.0})

``ZenohClient.drive(robot_id, request)`` (and ``drive_async``) iterates a robot's
command stream on its robot channel: the path, each ``StreamCommand``, the final
``RobotStatus`` (``docs/zenoh.md``, "Command streams").

The transport classes are imported on first use, so ``HttpClient`` users never load
Zenoh and ``ZenohClient`` users never load httpx.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from wayplan.models import (
    BuiltinMapInfo,
    PlannerInfo,
    PlanRequest,
    PlanResult,
    StreamDone,
    TimedTwist,
    ValidatePathRequest,
    ValidatePathResult,
)
from wayplan.transports.zenoh.protocol import Accepted, Progress, RobotStatus
from wayplan_client.errors import PROTOCOL, TIMEOUT, UNAVAILABLE, WayplanError

if TYPE_CHECKING:
    from wayplan_client.http import AsyncHttpClient, HttpClient, PlanPicture
    from wayplan_client.zenoh import ZenohClient
    from wayplan_client.zenoh_drive import AsyncRobotDrive, RobotDrive, StreamCommand

_LAZY = {
    "HttpClient": "wayplan_client.http",
    "AsyncHttpClient": "wayplan_client.http",
    "PlanPicture": "wayplan_client.http",
    "ZenohClient": "wayplan_client.zenoh",
    "RobotDrive": "wayplan_client.zenoh_drive",
    "AsyncRobotDrive": "wayplan_client.zenoh_drive",
    "StreamCommand": "wayplan_client.zenoh_drive",
}

__all__ = [
    "PROTOCOL",
    "TIMEOUT",
    "UNAVAILABLE",
    "Accepted",
    "AsyncHttpClient",
    "AsyncRobotDrive",
    "BuiltinMapInfo",
    "HttpClient",
    "PlanPicture",
    "PlanRequest",
    "PlanResult",
    "PlannerInfo",
    "Progress",
    "RobotDrive",
    "RobotStatus",
    "StreamCommand",
    "StreamDone",
    "TimedTwist",
    "ValidatePathRequest",
    "ValidatePathResult",
    "WayplanError",
    "ZenohClient",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'wayplan_client' has no attribute {name!r}")
