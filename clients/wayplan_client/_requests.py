"""Turn ``plan(request)`` / ``plan(**fields)`` arguments into the JSON body."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel
from pydantic_core import to_json


def body(request: BaseModel | dict[str, Any] | None, fields: dict[str, Any]) -> bytes:
    """The JSON payload for a request model, a dict, or keyword fields (merged over it).

    Dicts and keywords are sent as given, so the service (not the client) validates
    them and every transport reports the same errors.
    """
    if isinstance(request, BaseModel):
        if not fields:
            return request.model_dump_json(by_alias=True, exclude_unset=True).encode()
        request = request.model_dump(mode="json", by_alias=True, exclude_unset=True)
    merged = {**(request or {}), **{k: _plain(v) for k, v in fields.items()}}
    return to_json(merged)  # compact, and 4x faster than json.dumps on a 64x64 map list


def _plain(value: Any) -> Any:
    """Models (also inside lists and dicts) as JSON-ready values."""
    if isinstance(value, BaseModel):
        return value.model_dump(mode="json", by_alias=True, exclude_unset=True)
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    return value
