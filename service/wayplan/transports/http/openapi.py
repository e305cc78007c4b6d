"""What the OpenAPI document says beyond the routes: error replies, request bodies with
examples, the request models (the routes read raw bodies) and the request-id header."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fastapi import FastAPI
from pydantic.json_schema import models_json_schema

from wayplan.models import ErrorReply, PlanRequest, StreamDone, TimedTwist, ValidatePathRequest
from wayplan.transports.http.middleware import REQUEST_ID
from wayplan.transports.zenoh.protocol import Accepted, Progress

_ERRORS = {
    404: "INVALID_PLANNER (the message lists the valid planners) or MAP_NOT_FOUND",
    413: "PAYLOAD_TOO_LARGE (body over the limit, raw or decompressed) or MAP_TOO_LARGE",
    406: "INVALID_REQUEST: an Accept header that names neither stream format",
    415: "INVALID_REQUEST: a Content-Encoding other than gzip",
    422: "INVALID_REQUEST (malformed JSON, wrong fields; details.loc points at the field) "
    "or INVALID_MAP",
    500: "INTERNAL: a bug in the service, never caused by the request",
    503: "BUSY: every worker and queue slot is taken; retry after Retry-After seconds",
}
_RETRY_AFTER = {
    "Retry-After": {
        "description": "seconds to wait before retrying",
        "schema": {"type": "integer", "minimum": 1},
    }
}


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """The ``responses`` of a route that can answer ``codes`` (and 500, as every route can)."""
    return {
        code: {
            "model": ErrorReply,
            "description": _ERRORS[code],
            **({"headers": _RETRY_AFTER} if code == 503 else {}),
        }
        for code in (*codes, 500)
    }


_DEMO = {"kind": "builtin", "name": "demo"}
_GRID = {
    "kind": "occupancy_grid",
    "width": 4,
    "height": 3,
    "resolution": 0.5,
    "origin": {"x": 0.0, "y": 0.0, "yaw": 0.0},
    "data": [0, 0, 0, 0, 0, 100, 100, 0, 0, 0, 0, 0],
}
_EXAMPLES: dict[str, dict[str, Any]] = {
    "PlanRequest": {
        "demo": {
            "summary": "A* across the builtin demo warehouse, in metres",
            "value": {
                "map": _DEMO,
                "start": {"x": 0.5, "y": 0.5},
                "goal": {"x": 9.0, "y": 1.0, "yaw": 1.57},
                "planner": "astar",
                "robot": {"radius": 0.1},
                "deadline_ms": 1000,
            },
        },
        "grid": {
            "summary": "Dijkstra on a 4 x 3 OccupancyGrid, by cell",
            "value": {
                "map": _GRID,
                "start": {"cell": [0, 0]},
                "goal": {"cell": [3, 2]},
                "planner": "dijkstra",
                "options": {"connectivity": 4},
            },
        },
    },
    "StepRequest": {
        "wall": {
            "summary": "One potential-field step: a wall 0.8 m ahead, seen by 5 beams",
            "value": {
                "avoider": "potential_field",
                "pose": {"x": 0.0, "y": 0.0, "yaw": 0.0},
                "goal": {"x": 4.0, "y": 1.0},
                "scan": {
                    "angle_min": -0.2,
                    "angle_max": 0.2,
                    "angle_increment": 0.1,
                    "range_min": 0.05,
                    "range_max": 8.0,
                    "ranges": [0.82, 0.8, 0.8, 0.8, "inf"],
                },
                "robot": {"radius": 0.2, "max_linear_speed": 0.5, "max_angular_speed": 1.5},
                "velocity": {"linear": 0.3, "angular": 0.0},
                "dt": 0.1,
                "state": None,
            },
        },
    },
    "ValidatePathRequest": {
        "cells": {
            "summary": "Is a cell path on the demo map still free?",
            "value": {"map": _DEMO, "cells": [[10, 10], [11, 11], [12, 12]]},
        },
    },
}


def json_body(model: type) -> dict[str, Any]:
    """The request body as OpenAPI sees it; the route reads the raw bytes itself."""
    name = model.__name__
    content = {"schema": {"$ref": f"#/components/schemas/{name}"}, "examples": _EXAMPLES[name]}
    return {"requestBody": {"required": True, "content": {"application/json": content}}}


def custom_openapi(app: FastAPI) -> Callable[[], dict[str, Any]]:
    """FastAPI's document plus the request models (the routes read raw bodies), the
    plan stream's event models and the request-id header of every operation.
    ``Content-Encoding: gzip`` is described in the POST operations' text rather than as
    a parameter: it changes how the body is sent, not what it says."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        doc = FastAPI.openapi(app)  # caches the same dict in app.openapi_schema
        events = [
            (model, "serialization") for model in (Accepted, Progress, TimedTwist, StreamDone)
        ]
        _, top = models_json_schema(
            [(PlanRequest, "validation"), (ValidatePathRequest, "validation"), *events],
            ref_template="#/components/schemas/{model}",
        )
        schemas = doc.setdefault("components", {}).setdefault("schemas", {})
        for name, schema in top["$defs"].items():
            schemas.setdefault(name, schema)
        id_header = {
            "schema": {"type": "string"},
            "description": "the client's request id if it sent 1-128 printable ASCII "
            "characters, otherwise a generated uuid4 hex",
        }
        for item in doc["paths"].values():
            for operation in item.values():
                params = operation.setdefault("parameters", [])
                params.append(
                    {
                        "name": REQUEST_ID,
                        "in": "header",
                        "required": False,
                        "schema": {"type": "string"},
                        "description": "echoed in the reply; generated if absent",
                    }
                )
                for reply in operation["responses"].values():
                    reply.setdefault("headers", {})[REQUEST_ID] = id_header
        return doc

    return openapi
