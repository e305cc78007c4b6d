"""The Zenoh transport's log lines and its tolerance of peers that are gone."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import zenoh

from wayplan.logs import log_fields

log = logging.getLogger("wayplan.zenoh")


def log_line(level: int, replica: str, **fields: Any) -> None:
    """One structured line per query or robot request, like the HTTP transport's."""
    log_fields(log, level, {"transport": "zenoh", "replica": replica, **fields})


def quietly(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> bool:
    """Call a Zenoh operation that may fail because the peer or session is gone."""
    try:
        fn(*args, **kwargs)
    except zenoh.ZError as exc:
        log.debug("zenoh: %s failed: %s", getattr(fn, "__name__", fn), exc)
        return False
    return True
