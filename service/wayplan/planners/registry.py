"""The planner registry: the single list every transport and the catalogue read.

A planner module registers itself with ``@register(name, description=...,
options=OptionsModel, map_kinds={"grid", "graph"}, capabilities=Capabilities(...))``
on its solve function. Capabilities say what a planner promises (cf. OMPL's
``PlannerSpecs``), so tests and clients select planners by promise, not by name.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel

from wayplan.catalogue import Catalogue
from wayplan.errors import InvalidPlanner, PlanStatus
from wayplan.options import Options, parse_options
from wayplan.planners.base import PlannerOutput, Problem, Termination

MapKind = Literal["grid", "graph"]
SolveFn = Callable[[Problem, BaseModel, Termination], PlannerOutput]


class PlannerOptions(Options):
    """Base of every planner's options model: unknown keys are errors, not ignored."""


@dataclass(frozen=True, slots=True)
class Capabilities:
    """What a planner promises with its default options. Nothing is promised unless
    declared, so a new planner is never held to a claim it did not make."""

    optimal: bool = False  # the least-cost path under the grid cost model
    complete: bool = False  # a path whenever one exists (else NO_VALID_PATH)
    # Checks the robot's body itself (robot.footprint, or the disc of robot.radius): the
    # engine gives it the map without inflation and only lethal (and unknown) cells
    # blocked, so a start inside the inflation band is not refused.
    body: bool = False
    # Outcomes other than SUCCEEDED that come with a (partial) path.
    partial_statuses: frozenset[PlanStatus] = frozenset()


@dataclass(frozen=True, slots=True)
class PlannerSpec:
    name: str
    description: str
    options: type[PlannerOptions]
    map_kinds: frozenset[MapKind]
    solve: SolveFn
    capabilities: Capabilities = Capabilities()

    def parse_options(self, raw: dict) -> PlannerOptions:
        return parse_options(self.options, raw, f"planner '{self.name}'")


_PLANNERS: Catalogue[PlannerSpec] = Catalogue("planner", InvalidPlanner, "wayplan.planners")


def register(
    name: str,
    *,
    description: str,
    options: type[PlannerOptions],
    map_kinds: Iterable[MapKind],
    capabilities: Capabilities = Capabilities(),
) -> Callable[[SolveFn], SolveFn]:
    def decorate(solve: SolveFn) -> SolveFn:
        _PLANNERS.add(
            PlannerSpec(name, description, options, frozenset(map_kinds), solve, capabilities)
        )
        return solve

    return decorate


def get(name: str) -> PlannerSpec:
    return _PLANNERS.get(name)


def all_planners() -> list[PlannerSpec]:
    return _PLANNERS.all()
