"""What the Zenoh transport accepts as a payload before the codec decodes it."""

from __future__ import annotations

import json

import zenoh

from wayplan.errors import InvalidRequest

JSON = zenoh.Encoding.APPLICATION_JSON
# Payload encodings taken as JSON text; anything else is INVALID_REQUEST. A plain
# ``session.get(payload=...)`` without an encoding sends zenoh/bytes.
JSON_LIKE = frozenset(
    {"application/json", "text/json", "zenoh/bytes", "zenoh/string", "text/plain"}
)


def check_encoding(encoding: zenoh.Encoding | None) -> None:
    if encoding is None:
        return
    name = str(encoding).split(";", 1)[0]
    if name not in JSON_LIKE:
        raise InvalidRequest(
            f"unsupported payload encoding {name!r}; send application/json",
            {"loc": ["encoding"], "encoding": str(encoding)},
        )


def peek_request_id(body: bytes) -> str | None:
    """A malformed request's own id, if it has a readable one, for the status reply."""
    try:
        value = json.loads(body)
    except ValueError:  # also UnicodeDecodeError
        return None
    rid = value.get("request_id") if isinstance(value, dict) else None
    return rid if isinstance(rid, str) and len(rid) <= 128 else None
