"""The avoider registry: the list every transport and ``GET /v1/avoiders`` read.

An avoider module registers itself with ``@register(name, description=...,
options=OptionsModel, modes=(...))`` on its step function.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from wayplan.avoiders.base import StepInput, StepOutput
from wayplan.catalogue import Catalogue
from wayplan.errors import InvalidAvoider
from wayplan.options import Options, parse_options

StepFn = Callable[[StepInput, Any, dict[str, Any]], StepOutput]


class AvoiderOptions(Options):
    """Base of every avoider's options model: unknown keys are errors, not ignored."""


@dataclass(frozen=True, slots=True)
class AvoiderSpec:
    name: str
    description: str
    options: type[AvoiderOptions]
    modes: tuple[str, ...]
    step: StepFn

    def parse_options(self, raw: dict) -> AvoiderOptions:
        return parse_options(self.options, raw, f"avoider '{self.name}'")


_AVOIDERS: Catalogue[AvoiderSpec] = Catalogue("avoider", InvalidAvoider, "wayplan.avoiders")


def register(
    name: str, *, description: str, options: type[AvoiderOptions], modes: Iterable[str]
) -> Callable[[StepFn], StepFn]:
    def decorate(step: StepFn) -> StepFn:
        _AVOIDERS.add(AvoiderSpec(name, description, options, tuple(modes), step))
        return step

    return decorate


def get(name: str) -> AvoiderSpec:
    return _AVOIDERS.get(name)


def all_avoiders() -> list[AvoiderSpec]:
    return _AVOIDERS.all()
