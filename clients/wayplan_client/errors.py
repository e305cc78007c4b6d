"""The one exception every client raises for an error reply or a failed exchange."""

from __future__ import annotations

import json
from typing import Any

# Codes the service sends are wayplan.errors.ErrorCode values (INVALID_REQUEST, BUSY, ...).
# The clients add three of their own, for failures no service reply describes:
UNAVAILABLE = "UNAVAILABLE"  # no replica or server could be reached, or one died mid-request
TIMEOUT = "TIMEOUT"  # no reply within the client's timeout
PROTOCOL = "PROTOCOL"  # a reply that is not what the protocol says (not JSON, wrong shape)


class WayplanError(Exception):
    """An error reply (``{"error": {"code", "message", "details"}}``) or a client-side failure.

    ``http_status`` is set by the HTTP clients; ``replica`` by the Zenoh client when a
    replica sent the error.
    """

    def __init__(
        self,
        code: str,
        message: str,
        details: Any = None,
        *,
        http_status: int | None = None,
        replica: str | None = None,
    ) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message
        self.details = details
        self.http_status = http_status
        self.replica = replica

    @classmethod
    def from_body(
        cls, body: bytes, *, http_status: int | None = None, replica: str | None = None
    ) -> WayplanError:
        """Parse an error body; anything else becomes a PROTOCOL error quoting it."""
        try:
            error = json.loads(body)["error"]
            code, message = error["code"], error["message"]
            if not isinstance(code, str) or not isinstance(message, str):
                raise TypeError("code and message must be strings")
        except (ValueError, KeyError, TypeError):
            text = body[:200].decode("utf-8", "replace")
            return cls(
                PROTOCOL,
                f"unexpected error reply: {text!r}",
                None,
                http_status=http_status,
                replica=replica,
            )
        return cls(code, message, error.get("details"), http_status=http_status, replica=replica)
