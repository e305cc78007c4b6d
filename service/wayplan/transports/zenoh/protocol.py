"""The Zenoh wire protocol, shared by the service and the client (no ``zenoh`` import here).

Key expressions, the reply attachment, the stream models and the robot-channel
ownership rule. ``docs/zenoh.md`` describes the same protocol for robots that
speak plain Zenoh.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable
from typing import Any, Literal
from urllib.parse import quote, unquote

from pydantic import BaseModel, ConfigDict, Field

SERVICES = ("plan", "validate-path", "planners", "step", "avoiders")
STEP_SERVICES = frozenset({"step"})  # served from the step pool, never behind plans

KIND_ACCEPTED = "accepted"
KIND_PROGRESS = "progress"
KIND_RESULT = "result"
KIND_ERROR = "error"  # a robot-channel step that failed: the body is the error reply
KIND_CMD_VEL = "cmd_vel"  # a geometry_msgs/Twist on a robot's cmd_vel key
Kind = Literal["accepted", "progress", "result", "error"]

# Robot status values besides the PlanStatus values (SUCCEEDED, ...) and the ErrorCode
# values (INVALID_REQUEST, BUSY, ...).
STATUS_ACCEPTED = "ACCEPTED"

# A key-expression chunk we are willing to put a replica or robot id into: no '/', no
# wildcards or reserved characters, and nothing that breaks the attachment syntax.
_CHUNK = re.compile(r"[A-Za-z0-9_.:@+-]{1,128}")


def check_chunk(value: str, what: str) -> str:
    """``value`` if it can be one key-expression chunk, else ValueError."""
    if not _CHUNK.fullmatch(value):
        raise ValueError(
            f"{what} {value!r} must be 1-128 characters from [A-Za-z0-9_.:@+-] "
            "(it becomes one Zenoh key-expression chunk)"
        )
    return value


class Keys:
    """Every key expression of one namespace (default ``wayplan``)."""

    def __init__(self, namespace: str = "wayplan") -> None:
        namespace = namespace.strip("/")
        if not namespace or any(c in namespace for c in "*$?#") or "//" in namespace:
            raise ValueError(f"invalid Zenoh namespace {namespace!r}")
        self.namespace = namespace

    def service(self, name: str) -> str:
        """The shared key: Zenoh routes a query on it to one replica."""
        return f"{self.namespace}/{name}"

    def replica_service(self, replica_id: str, name: str) -> str:
        """The same service on one replica only."""
        return f"{self.namespace}/replica/{replica_id}/{name}"

    def alive(self, replica_id: str) -> str:
        return f"{self.namespace}/alive/{replica_id}"

    @property
    def alive_any(self) -> str:
        return f"{self.namespace}/alive/*"

    def replica_of_alive(self, key: str) -> str | None:
        """The replica id of a liveliness key, or None if ``key`` is not one."""
        prefix = f"{self.namespace}/alive/"
        rest = key[len(prefix) :] if key.startswith(prefix) else ""
        return rest if rest and "/" not in rest else None

    @property
    def robot_request_any(self) -> str:
        return f"{self.namespace}/robot/*/plan/request"

    def robot_request(self, robot_id: str) -> str:
        return f"{self.namespace}/robot/{robot_id}/plan/request"

    @property
    def robot_step_request_any(self) -> str:
        return f"{self.namespace}/robot/*/step/request"

    def robot_step_request(self, robot_id: str) -> str:
        return f"{self.namespace}/robot/{robot_id}/step/request"

    def robot_cmd_vel(self, robot_id: str) -> str:
        return f"{self.namespace}/robot/{robot_id}/cmd_vel"

    def robot_step_status(self, robot_id: str) -> str:
        return f"{self.namespace}/robot/{robot_id}/step/status"

    def robot_of_request(self, key: str, channel: str = "plan") -> str | None:
        """The robot id of ``<ns>/robot/<id>/<channel>/request``, or None."""
        return self.robot_of(key, f"{channel}/request")

    def robot_of(self, key: str, suffix: str) -> str | None:
        """The robot id of ``<ns>/robot/<id>/<suffix>``, or None."""
        prefix, suffix = f"{self.namespace}/robot/", f"/{suffix}"
        if not (key.startswith(prefix) and key.endswith(suffix)):
            return None
        robot = key[len(prefix) : -len(suffix)]
        return robot if robot and "/" not in robot else None

    def robot_stop(self, robot_id: str) -> str:
        return f"{self.namespace}/robot/{robot_id}/stop"

    @property
    def robot_stop_any(self) -> str:
        return f"{self.namespace}/robot/*/stop"

    def robot_heartbeat(self, robot_id: str) -> str:
        return f"{self.namespace}/robot/{robot_id}/heartbeat"

    @property
    def robot_heartbeat_any(self) -> str:
        return f"{self.namespace}/robot/*/heartbeat"

    def robot_path(self, robot_id: str) -> str:
        return f"{self.namespace}/robot/{robot_id}/path"

    def robot_status(self, robot_id: str) -> str:
        return f"{self.namespace}/robot/{robot_id}/status"


# ----------------------------------------------------------------- attachment


def attachment(kind: str, replica_id: str, **fields: object) -> bytes:
    """The attachment of every reply: Zenoh selector-parameter syntax, ``;``-separated.
    Extra ``fields`` (a command's ``request_id``, ``seq``, ``t``) are percent-encoded,
    so a request id cannot break the syntax."""
    text = f"kind={kind};replica={replica_id}"
    for name, value in fields.items():
        text += f";{name}={quote(str(value), safe='')}"
    return text.encode()


def parse_attachment(raw: bytes | None) -> dict[str, str]:
    """``kind=result;replica=a`` -> ``{"kind": "result", "replica": "a"}`` (lenient;
    values are percent-decoded)."""
    if not raw:
        return {}
    fields: dict[str, str] = {}
    for part in raw.decode("utf-8", "replace").split(";"):
        key, sep, value = part.partition("=")
        if sep and key:
            fields[key.strip()] = unquote(value.strip())
    return fields


# --------------------------------------------------------------------- models


class _Wire(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Accepted(_Wire):
    """First reply to a ``plan`` query: a worker took it and it is well-formed."""

    kind: Literal["accepted"] = "accepted"
    request_id: str
    replica: str
    planner: str


class Progress(_Wire):
    """Sent while a plan runs, at most every ``interval`` (100 ms by default)."""

    kind: Literal["progress"] = "progress"
    request_id: str
    replica: str
    expanded: int = Field(description="nodes expanded so far")
    elapsed_ms: float = Field(description="since the replica received the query")


class RobotStatus(_Wire):
    """Published on ``<ns>/robot/<robot-id>/status`` for each robot-channel request."""

    robot_id: str
    request_id: str | None = Field(description="the request's id, or one the replica made up")
    status: str = Field(
        description="ACCEPTED, then a PlanStatus (SUCCEEDED, NO_VALID_PATH, ...) or an "
        "ErrorCode (INVALID_REQUEST, BUSY, ...); or why the request ended early: a "
        "StreamStop (SUPERSEDED, STOPPED, HEARTBEAT_LOST) or CANCELED (replica shutdown)"
    )
    message: str = ""
    details: Any = Field(None, description="an error's details, as in the error body")
    replica: str
    commands_sent: int | None = Field(
        None,
        description="requests with commands, in the final status: the cmd_vel messages "
        "published (absent for requests without commands)",
    )
    duration_s: float | None = Field(
        None,
        description="requests with commands, in the final status: s from the first "
        "command published to the last",
    )

    def to_json(self) -> bytes:
        """The status as JSON; the stream fields only when set, so a status of a request
        without commands reads as it did before they existed."""
        unset = {name for name in _STREAM_FIELDS if getattr(self, name) is None}
        return self.model_dump_json(exclude=unset).encode()


_STREAM_FIELDS = ("commands_sent", "duration_s")


# ------------------------------------------------------------------ ownership


def weight(replica_id: str, robot_id: str) -> int:
    """Rendezvous weight: the first 8 bytes of SHA-256(replica "\\n" robot), big-endian."""
    digest = hashlib.sha256(f"{replica_id}\n{robot_id}".encode()).digest()
    return int.from_bytes(digest[:8], "big")


def owner(robot_id: str, replicas: Iterable[str]) -> str | None:
    """The replica that serves ``robot_id``'s channel: highest weight, ties to the larger id.

    Highest-random-weight hashing: when a replica leaves, only its robots move, and
    every replica that sees the same live set picks the same owner without talking.
    """
    return max(replicas, key=lambda r: (weight(r, robot_id), r), default=None)
