"""Typed failures and the codes they map to, in one place.

Two families, as in Nav2's planner server:

* ``RequestError``: the request cannot be run at all (bad JSON, unknown planner,
  malformed map, too large, server busy). Transports turn these into 4xx/503
  replies with an ``{"error": {"code", "message", "details"}}`` body.
* ``PlanningFailure``: the request was run and planning failed (start occupied,
  no path, timeout, ...). The engine turns these into a normal result whose
  ``status`` carries the code, so a client handles every planning outcome alike.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any, ClassVar


class PlanStatus(StrEnum):
    """Outcome of one planning call (cf. OMPL PlannerStatus, Nav2 error codes)."""

    SUCCEEDED = "SUCCEEDED"
    START_OUTSIDE_MAP = "START_OUTSIDE_MAP"
    GOAL_OUTSIDE_MAP = "GOAL_OUTSIDE_MAP"
    START_OCCUPIED = "START_OCCUPIED"
    GOAL_OCCUPIED = "GOAL_OCCUPIED"
    NO_VALID_PATH = "NO_VALID_PATH"
    TIMEOUT = "TIMEOUT"
    CANCELED = "CANCELED"
    # A local planner (potential field) stopped in a basin: the result still carries the
    # partial path from the start to where it stopped (``PlannerOutput.status``).
    LOCAL_MINIMUM = "LOCAL_MINIMUM"
    # The path was found, but the robot following it (the plan's ``commands``) would
    # hit something, or not arrive within ``max_duration_s``: the result carries both.
    COLLISION_PREDICTED = "COLLISION_PREDICTED"
    GOAL_NOT_REACHED = "GOAL_NOT_REACHED"


class StreamStop(StrEnum):
    """Why a command stream ended before its last command (the final status then
    carries this instead of the plan's status)."""

    SUPERSEDED = "SUPERSEDED"  # a newer request for the same robot took over
    STOPPED = "STOPPED"  # a message on the robot's stop key
    HEARTBEAT_LOST = "HEARTBEAT_LOST"  # the robot went silent for heartbeat_timeout_s


class StepStatus(StrEnum):
    """Outcome of one online-avoider step: where the robot stands after this command."""

    RUNNING = "RUNNING"
    GOAL_REACHED = "GOAL_REACHED"
    UNREACHABLE = "UNREACHABLE"
    LOCAL_MINIMUM = "LOCAL_MINIMUM"


class ErrorCode(StrEnum):
    """Why a request could not be run."""

    INVALID_REQUEST = "INVALID_REQUEST"
    INVALID_PLANNER = "INVALID_PLANNER"
    INVALID_AVOIDER = "INVALID_AVOIDER"
    INVALID_STATE = "INVALID_STATE"
    INVALID_MAP = "INVALID_MAP"
    MAP_NOT_FOUND = "MAP_NOT_FOUND"
    MAP_TOO_LARGE = "MAP_TOO_LARGE"
    PAYLOAD_TOO_LARGE = "PAYLOAD_TOO_LARGE"
    REPLY_TOO_LARGE = "REPLY_TOO_LARGE"
    BUSY = "BUSY"
    INTERNAL = "INTERNAL"


class RequestError(Exception):
    """A request that cannot be run; carries its wire code and HTTP status."""

    code: ClassVar[ErrorCode] = ErrorCode.INVALID_REQUEST
    http_status: ClassVar[int] = 422

    def __init__(
        self, message: str, details: list[dict[str, Any]] | dict[str, Any] | None = None
    ) -> None:
        super().__init__(message)
        self.message = message
        self.details = error_details(details, message=message, code=self.code)

    def detail(self, key: str, default: Any = None) -> Any:
        """``key`` from the first detail that has it (``retry_after_s``, ``valid``, ...)."""
        return next((item[key] for item in self.details if key in item), default)

    def to_body(self) -> dict[str, Any]:
        return {
            "error": {"code": self.code.value, "message": self.message, "details": self.details}
        }


def error_details(
    details: list[dict[str, Any]] | dict[str, Any] | None, *, message: str, code: ErrorCode
) -> list[dict[str, Any]]:
    """The one shape of an error's ``details``: a list of ``{"loc", "msg", "type", ...}``.

    ``loc`` is the path to the offending field (``[]`` for the request as a whole),
    ``msg`` a sentence and ``type`` a machine-readable kind (pydantic's error types, or
    the error code in lower case); any other keys are facts about the error, such as
    ``valid`` (the valid names) or ``max_cells``. A single dict becomes a one-item list
    carrying the error's message, and no details an empty list.
    """
    if details is None:
        return []
    items = [details] if isinstance(details, dict) else list(details)
    return [
        {
            "loc": list(item.get("loc", [])),
            "msg": item.get("msg", message),
            "type": item.get("type", code.value.lower()),
            **{key: value for key, value in item.items() if key not in _ITEM_KEYS},
        }
        for item in items
    ]


_ITEM_KEYS = frozenset({"loc", "msg", "type"})


class InvalidRequest(RequestError):
    code = ErrorCode.INVALID_REQUEST
    http_status = 422


class InvalidPlanner(RequestError):
    code = ErrorCode.INVALID_PLANNER
    http_status = 404


class InvalidAvoider(RequestError):
    code = ErrorCode.INVALID_AVOIDER
    http_status = 404


class InvalidState(RequestError):
    """A step's ``state`` token is forged, tampered with, from another avoider or version,
    or signed by a key this replica does not hold."""

    code = ErrorCode.INVALID_STATE
    http_status = 422


class InvalidMap(RequestError):
    code = ErrorCode.INVALID_MAP
    http_status = 422


class MapNotFound(RequestError):
    code = ErrorCode.MAP_NOT_FOUND
    http_status = 404


class MapTooLarge(RequestError):
    code = ErrorCode.MAP_TOO_LARGE
    http_status = 413


class PayloadTooLarge(RequestError):
    code = ErrorCode.PAYLOAD_TOO_LARGE
    http_status = 413

    @classmethod
    def over(cls, size: int, limit: int, what: str = "request body") -> PayloadTooLarge:
        """``what`` (at least ``size`` bytes) is over the ``max_body_bytes`` limit."""
        return cls(
            f"the {what} exceeds the limit of {limit} bytes",
            {"max_body_bytes": limit, "received_at_least": size},
        )


class ReplyTooLarge(RequestError):
    """The result would exceed ``max_reply_bytes``; refused before it is encoded. A
    smaller ``field_size`` (or no field) makes a reply smaller; base64 saves the
    client's parsing more than bytes."""

    code = ErrorCode.REPLY_TOO_LARGE
    http_status = 422

    @classmethod
    def over(cls, size: int, limit: int) -> ReplyTooLarge:
        return cls(
            f"the reply would take about {size} bytes, over the limit of {limit} bytes",
            {"max_reply_bytes": limit, "estimated_bytes": size},
        )


class Busy(RequestError):
    code = ErrorCode.BUSY
    http_status = 503


class PlanningFailure(Exception):
    """Planning ran and failed; ``status`` is what the result reports."""

    status: ClassVar[PlanStatus]

    def __init__(self, message: str, *, expanded: int = 0, annotations: Any = None) -> None:
        super().__init__(message)
        self.message = message
        self.expanded = expanded
        # What the planner explored before failing (a wayplan.models.PlanAnnotations),
        # reported with the status.
        self.annotations = annotations


class StartOutsideMap(PlanningFailure):
    status = PlanStatus.START_OUTSIDE_MAP


class GoalOutsideMap(PlanningFailure):
    status = PlanStatus.GOAL_OUTSIDE_MAP


class StartOccupied(PlanningFailure):
    status = PlanStatus.START_OCCUPIED


class GoalOccupied(PlanningFailure):
    status = PlanStatus.GOAL_OCCUPIED


class NoValidPath(PlanningFailure):
    status = PlanStatus.NO_VALID_PATH


class PlannerTimedOut(PlanningFailure):
    status = PlanStatus.TIMEOUT


class PlanCanceled(PlanningFailure):
    status = PlanStatus.CANCELED
