"""Decoding and encoding shared by every transport, so HTTP and Zenoh agree byte for byte."""

from __future__ import annotations

import json
from typing import Any, TypeVar

import pydantic_core
from pydantic import BaseModel, ValidationError

from wayplan import replies
from wayplan.errors import ErrorCode, InvalidRequest, RequestError
from wayplan.maps.graph_rows import lift_graph_rows
from wayplan.models import PlanRequest, PlanResult

M = TypeVar("M", bound=BaseModel)


def validation_details(exc: ValidationError) -> list[dict[str, Any]]:
    """pydantic errors as JSON-safe dicts pointing at the offending field."""
    return [
        {"loc": list(err["loc"]), "msg": err["msg"], "type": err["type"]}
        for err in exc.errors(include_url=False, include_context=False, include_input=False)
    ]


def decode(model: type[M], payload: bytes | str | dict) -> M:
    """Parse and validate a JSON payload into ``model`` or raise InvalidRequest.

    The text is parsed first (``pydantic_core.from_json``) and the objects validated
    after: on a body of long base64 strings (a graph's columns) that is half the time
    of ``model_validate_json``, and two shorter stretches holding the GIL, not one."""
    rows = None
    if model is PlanRequest and isinstance(payload, bytes | bytearray | memoryview):
        lifted = lift_graph_rows(payload)  # a large graph's rows, without the GIL
        if lifted is not None:
            payload, rows = lifted
    if not isinstance(payload, dict):
        try:
            payload = pydantic_core.from_json(payload)
        except ValueError as exc:
            details = [{"loc": [], "msg": f"Invalid JSON: {exc}"[:200], "type": "json_invalid"}]
            raise InvalidRequest("the body is not valid JSON", details) from None
    try:
        validated = model.model_validate(payload)
    except ValidationError as exc:
        details = validation_details(exc)
        if details and details[0]["type"] == "json_invalid":
            raise InvalidRequest("the body is not valid JSON", details) from None
        raise InvalidRequest(f"invalid {model.__name__}", details) from None
    except UnicodeDecodeError:
        raise InvalidRequest("the body is not UTF-8 JSON") from None
    if rows is not None:
        rows.restore(validated)
    return validated


def error_body(exc: Exception) -> dict[str, Any]:
    """The ``{"error": {...}}`` body for any exception; unexpected ones hide their text."""
    if isinstance(exc, RequestError):
        return exc.to_body()
    return {"error": {"code": ErrorCode.INTERNAL.value, "message": "internal error", "details": []}}


def encode(model: BaseModel) -> bytes:
    if isinstance(model, PlanResult):
        return replies.encode(model)  # the path without a Python object per pose
    return model.model_dump_json().encode()


def encode_body(model: BaseModel) -> bytes | memoryview:
    """:func:`encode`, a plan result's reply left in the buffer it was written to (a
    body for a transport that takes any bytes-like object)."""
    if isinstance(model, PlanResult):
        return replies.encode_view(model)
    return encode(model)


def encode_json(body: dict[str, Any]) -> bytes:
    return json.dumps(body, separators=(",", ":")).encode()
