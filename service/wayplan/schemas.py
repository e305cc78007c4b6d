"""Write one JSON Schema file per wire model: ``python -m wayplan.schemas DIR`` (``make schemas``).

Request models are written in validation mode (what a client may send, defaults
optional), reply models in serialization mode (what the service sends, every
field present). The files are the contract non-Python clients build against; a
test regenerates them and fails if the checked-in copies differ.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Literal

from pydantic import BaseModel

from wayplan import models
from wayplan.transports.zenoh import protocol as zenoh_protocol

Mode = Literal["validation", "serialization"]

MODELS: dict[str, tuple[type[BaseModel], Mode]] = {
    "PlanRequest": (models.PlanRequest, "validation"),
    "PlanResult": (models.PlanResult, "serialization"),
    "ValidatePathRequest": (models.ValidatePathRequest, "validation"),
    "ValidatePathResult": (models.ValidatePathResult, "serialization"),
    "StepRequest": (models.StepRequest, "validation"),
    "StepResult": (models.StepResult, "serialization"),
    "PlannerInfo": (models.PlannerInfo, "serialization"),
    "AvoiderInfo": (models.AvoiderInfo, "serialization"),
    "BuiltinMapInfo": (models.BuiltinMapInfo, "serialization"),
    "ErrorReply": (models.ErrorReply, "serialization"),
    "HealthReply": (models.HealthReply, "serialization"),
    "ReadinessReply": (models.ReadinessReply, "serialization"),
    "ServiceStatus": (models.ServiceStatus, "serialization"),
    # Plan streams (HTTP /v1/plan/stream events, Zenoh robot command streams)
    "TimedTwist": (models.TimedTwist, "serialization"),
    "StreamDone": (models.StreamDone, "serialization"),
    # Streamed plan replies: Zenoh plan queries and HTTP /v1/plan/stream events
    "Accepted": (zenoh_protocol.Accepted, "serialization"),
    "Progress": (zenoh_protocol.Progress, "serialization"),
    # Zenoh-only: the robot-channel status
    "RobotStatus": (zenoh_protocol.RobotStatus, "serialization"),
}

DIALECT = "https://json-schema.org/draft/2020-12/schema"


def schema_of(model: type[BaseModel], mode: Mode) -> dict:
    schema = model.model_json_schema(mode=mode)
    return {"$schema": DIALECT, "$id": f"{model.__name__}.json", **schema}


def render(name: str) -> str:
    model, mode = MODELS[name]
    return json.dumps(schema_of(model, mode), indent=2, sort_keys=True) + "\n"


def write_all(directory: Path) -> list[Path]:
    """Write every schema into ``directory``; returns the files written."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name in MODELS:
        path = directory / f"{name}.json"
        path.write_text(render(name), encoding="utf-8")
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m wayplan.schemas DIR", file=sys.stderr)
        return 2
    for path in write_all(Path(args[0])):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
