"""Helpers every decoder shares: the size guard, base64 and the origin conversion."""

from __future__ import annotations

import base64
import binascii
import math
from typing import Any

from wayplan.errors import InvalidMap, MapTooLarge
from wayplan.grid import Origin
from wayplan.models import MapOrigin


def check_size(width: int, height: int, *, max_cells: int, kind: str) -> None:
    """Refuse a map larger than ``max_cells`` from its declared size alone.

    Called before any pixel or cell is decoded, so an oversized request costs
    no more than reading its header.
    """
    cells = width * height
    if cells > max_cells:
        raise MapTooLarge(
            f"{kind} map has {cells} cells ({width} x {height}); the limit is {max_cells}",
            {
                "kind": kind,
                "width": width,
                "height": height,
                "cells": cells,
                "max_cells": max_cells,
            },
        )


def b64decode(text: str, *, field: str, kind: str) -> bytes:
    """Strict base64 decoding; whitespace (line wrapping by ``base64`` tools) is ignored."""
    compact = "".join(text.split())
    try:
        return base64.b64decode(compact, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise InvalidMap(
            f"{kind} map: '{field}' is not valid base64 ({exc})", {"kind": kind, "field": field}
        ) from None


def to_origin(origin: MapOrigin) -> Origin:
    return Origin(origin.x, origin.y, origin.yaw)


def finite_number(value: Any) -> float | None:
    """``value`` as a float if it is a real, finite number (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:  # an int beyond float range
        return None
    return number if math.isfinite(number) else None
