"""``POST /v1/plan`` with ``Accept: image/png``: the plan's picture instead of its JSON.

Content negotiation lives here: :func:`preference` reads ``Accept`` for this and for
the plan stream's formats (:mod:`.events`). The picture is the body; the result's
headline numbers travel in ``X-Wayplan-*`` headers (docs/http.md lists them), so a
caller that only wants to look at a plan needs no second request.
"""

from __future__ import annotations

from typing import Any

from fastapi.responses import Response

from wayplan.engine import PlanOutcome

PNG = "image/png"
JSON = "application/json"

HEADERS = {
    "X-Wayplan-Status": "the result's status (SUCCEEDED, NO_VALID_PATH, ...)",
    "X-Wayplan-Cost": "the path's cost in grid cost units (absent without a path)",
    "X-Wayplan-Length-M": "the path's length in metres (absent without a path)",
    "X-Wayplan-Expanded": "cells the search expanded",
    "X-Wayplan-Planning-Time-Ms": "planning time in milliseconds",
}

# The OpenAPI ``responses`` entry of the plan route's 200: JSON (the model) or PNG.
OPENAPI_200: dict[str, Any] = {
    "description": "the result as JSON, or with `Accept: image/png` its picture",
    "content": {PNG: {"schema": {"type": "string", "format": "binary"}}},
    "headers": {
        name: {"description": f"with image/png: {text}", "schema": {"type": "string"}}
        for name, text in HEADERS.items()
    },
}


def wants_png(accept: str | None) -> bool:
    """Whether an ``Accept`` header prefers image/png to application/json: by quality,
    then by how specifically each is named (``image/png`` over ``image/*`` over
    ``*/*``). A tie, a missing header or an unparsable one keeps JSON, the default."""
    if not accept:
        return False
    png = preference(accept, PNG)
    return png[0] > 0 and png > preference(accept, JSON)


def preference(accept: str, media_type: str) -> tuple[float, int]:
    """(quality, specificity) of ``media_type`` under the most specific matching range."""
    kind = media_type.split("/")[0]
    best = (0.0, -1)
    for item in accept[:1024].split(",")[:32]:  # a hostile header costs a bounded parse
        name, *params = (part.strip() for part in item.split(";"))
        name = name.lower()
        specificity = {media_type: 2, f"{kind}/*": 1, "*/*": 0}.get(name)
        if specificity is None or specificity < best[1]:
            continue
        quality = 1.0
        for param in params:
            key, _, value = param.partition("=")
            if key.strip().lower() == "q":
                try:
                    quality = min(1.0, max(0.0, float(value)))
                except ValueError:
                    quality = 0.0
        if specificity > best[1]:
            best = (quality, specificity)
    return best if best[1] >= 0 else (0.0, -1)


def png_reply(outcome: PlanOutcome) -> Response:
    """The picture of a plan, with the result's numbers in headers."""
    from wayplan.render import plan_png  # Pillow and the drawing code load on first use

    result = outcome.result
    headers = {
        "X-Wayplan-Status": result.status.value,
        "X-Wayplan-Expanded": str(result.expanded),
        "X-Wayplan-Planning-Time-Ms": f"{result.planning_time_ms:.3f}",
        "Vary": "Accept",
    }
    if result.cost is not None:
        headers["X-Wayplan-Cost"] = repr(float(result.cost))
    if result.length_m is not None:
        headers["X-Wayplan-Length-M"] = repr(float(result.length_m))
    return Response(plan_png(outcome), media_type=PNG, headers=headers)
