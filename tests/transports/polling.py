"""Waiting on a condition another thread or process makes true, with a bound."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_for(condition: Callable[[], bool], timeout_s: float) -> float | None:
    """Seconds until ``condition()`` held (polled every 10 ms), None on timeout."""
    started = time.monotonic()
    while not condition():
        if time.monotonic() - started > timeout_s:
            return None
        time.sleep(0.01)
    return time.monotonic() - started
