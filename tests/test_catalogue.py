"""The planner and avoider catalogues import a plugin's module only when it is asked for
by name: ``MODULES`` in each package names the ids each module registers, and must say
exactly what the modules register."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import wayplan.avoiders
import wayplan.planners
from wayplan.avoiders import registry as avoider_registry
from wayplan.errors import InvalidAvoider, InvalidPlanner
from wayplan.planners import registry as planner_registry

REPO = Path(__file__).resolve().parents[1]


def test_every_planner_is_registered_by_the_module_listed_for_it() -> None:
    listed = {
        name: f"wayplan.planners.{module}"
        for module, names in wayplan.planners.MODULES.items()
        for name in names
    }
    registered = {spec.name: spec.solve.__module__ for spec in planner_registry.all_planners()}
    assert registered == listed


def test_every_avoider_is_registered_by_the_module_listed_for_it() -> None:
    listed = {
        name: f"wayplan.avoiders.{module}"
        for module, names in wayplan.avoiders.MODULES.items()
        for name in names
    }
    registered = {spec.name: spec.step.__module__ for spec in avoider_registry.all_avoiders()}
    assert registered == listed


def test_an_unknown_name_lists_every_valid_one() -> None:
    with pytest.raises(InvalidPlanner) as planner:
        planner_registry.get("nope")
    assert planner.value.detail("valid") == sorted(
        name for names in wayplan.planners.MODULES.values() for name in names
    )
    with pytest.raises(InvalidAvoider) as avoider:
        avoider_registry.get("nope")
    assert avoider.value.detail("valid") == sorted(
        name for names in wayplan.avoiders.MODULES.values() for name in names
    )


def fresh_process(program: str) -> list:
    env = {**os.environ, "PYTHONPATH": str(REPO / "service")}
    proc = subprocess.run(
        [sys.executable, "-c", program],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.mark.parametrize(
    ("catalogue", "name", "module"),
    [
        ("planners", "dijkstra", "astar"),
        ("planners", "bug2", "bug"),
        ("avoiders", "potential_field", "potential_field"),
    ],
)
def test_a_lookup_by_name_imports_that_plugin_module_only(
    catalogue: str, name: str, module: str
) -> None:
    program = f"""
import json, sys
import wayplan.{catalogue} as package
from wayplan.{catalogue} import registry
registry.get({name!r})
print(json.dumps(sorted(m for m in package.MODULES if f"wayplan.{catalogue}." + m in sys.modules)))
"""
    assert fresh_process(program) == [module]
