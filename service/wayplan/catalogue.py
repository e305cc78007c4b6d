"""A named catalogue of plugins (planners, avoiders): registered once at import, looked
up by id; an unknown id is the catalogue's own RequestError listing the valid ids.

The builtin plugins live in a package whose ``MODULES`` maps each module to the ids it
registers, so a lookup imports only the module of the id asked for (a one-shot
``wayplan plan`` then loads one planner's code and kernels, not every planner's)."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Generic, Protocol, TypeVar


class _Named(Protocol):
    @property
    def name(self) -> str: ...


S = TypeVar("S", bound=_Named)


class Catalogue(Generic[S]):
    def __init__(self, what: str, unknown: Callable[[str, dict], Exception], package: str):
        self._what = what
        self._unknown = unknown
        self._package = package  # holds the builtin plugin modules (see its MODULES)
        self._specs: dict[str, S] = {}

    def add(self, spec: S) -> None:
        if spec.name in self._specs:
            raise ValueError(f"{self._what} '{spec.name}' registered twice")
        self._specs[spec.name] = spec

    def _import(self, name: str | None) -> None:
        """Import the builtin module that registers ``name`` (every module if None)."""
        modules: dict[str, tuple[str, ...]] = importlib.import_module(self._package).MODULES
        for module, names in modules.items():
            if name is None or name in names:
                importlib.import_module(f"{self._package}.{module}")

    def get(self, name: str) -> S:
        spec = self._specs.get(name)
        if spec is None:
            self._import(name)
            spec = self._specs.get(name)
        if spec is None:
            self._import(None)  # the error lists every valid id
            valid = sorted(self._specs)
            shown = name if len(name) <= 64 else name[:61] + "..."
            raise self._unknown(
                f"unknown {self._what} '{shown}'; valid {self._what}s: {', '.join(valid)}",
                {"loc": [self._what], "valid": valid},
            )
        return spec

    def all(self) -> list[S]:
        self._import(None)
        return [self._specs[name] for name in sorted(self._specs)]
