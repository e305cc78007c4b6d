"""The Zenoh transport's log lines and its tolerance of peers that are gone."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from typing import Any

import zenoh

log = logging.getLogger("wayplan.zenoh")


def log_line(level: int, replica: str, **fields: Any) -> None:
    """One structured line per query or robot request, like the HTTP transport's."""
    if log.isEnabledFor(level):
        line = {"transport": "zenoh", "replica": replica, **fields}
        # The JSON formatter reads ``wayplan_fields``; other formatters get the text.
        log.log(level, "%s", JsonText(line), extra={"wayplan_fields": line})


class JsonText:
    """A log message rendered as JSON only if a formatter asks for the text."""

    __slots__ = ("fields",)

    def __init__(self, fields: dict[str, Any]) -> None:
        self.fields = fields

    def __str__(self) -> str:
        return json.dumps(self.fields, default=str)


def quietly(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> bool:
    """Call a Zenoh operation that may fail because the peer or session is gone."""
    try:
        fn(*args, **kwargs)
    except zenoh.ZError as exc:
        log.debug("zenoh: %s failed: %s", getattr(fn, "__name__", fn), exc)
        return False
    return True
