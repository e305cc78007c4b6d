"""The checked-in ``schemas/`` match the wire models; regenerate with ``make schemas``."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from wayplan import schemas
from wayplan.models import PlanRequest

CHECKED_IN = Path(__file__).resolve().parents[2] / "schemas"


def test_checked_in_schemas_match_the_models(tmp_path: Path) -> None:
    written = {path.name for path in schemas.write_all(tmp_path)}
    present = {path.name for path in CHECKED_IN.glob("*.json")}
    assert present == written, "schemas/ has missing or extra files: run `make schemas`"
    for name in sorted(written):
        fresh = (tmp_path / name).read_text(encoding="utf-8")
        assert (CHECKED_IN / name).read_text(encoding="utf-8") == fresh, (
            f"schemas/{name} is out of date: run `make schemas`"
        )


@pytest.mark.parametrize("name", sorted(schemas.MODELS))
def test_each_schema_is_valid_json_schema(name: str) -> None:
    schema = json.loads((CHECKED_IN / f"{name}.json").read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)


def test_a_request_the_model_accepts_passes_its_schema() -> None:
    body = {
        "map": {"kind": "occupancy_grid", "width": 2, "height": 1, "data": [0, 100]},
        "start": {"cell": [0, 0]},
        "goal": {"x": 0.01, "y": 0.01},
        "planner": "astar",
    }
    PlanRequest.model_validate(body)
    schema = json.loads((CHECKED_IN / "PlanRequest.json").read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator(schema).validate(body)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft202012Validator(schema).validate({**body, "start": {"cel": [0, 0]}})


def test_the_generator_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert schemas.main([str(tmp_path / "out")]) == 0
    assert len(capsys.readouterr().out.splitlines()) == len(schemas.MODELS)
    assert schemas.main([]) == 2
