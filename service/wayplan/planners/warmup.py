"""Compile (or load from the numba cache) kernels by solving a tiny problem (and building
a tiny graph, which compiles the graph decoding kernels), and report what the numba cache
holds for each kernel.

A planner may fail on the toy problem (a local planner stuck in its basin, a status it
raises): warming up is about compiling, so a planning failure is not an error here.
A body planner (``Capabilities.body``) also solves it with a footprint, which loads
the polygon kernels."""

from __future__ import annotations

import contextlib
import importlib
import pkgutil
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel

from wayplan import kernels
from wayplan.errors import PlanningFailure
from wayplan.graph import Graph
from wayplan.grid import Grid
from wayplan.kernels.b64 import decode_base64
from wayplan.kernels.lookup import lookup_cells
from wayplan.models import GraphMap, KernelState, MapSpec, PlanRequest
from wayplan.planners import registry
from wayplan.planners.base import GraphProblem, GridProblem, PlannerOutput, Problem, Termination
from wayplan.planners.registry import PlannerOptions, PlannerSpec

FOOTPRINT = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]])


@dataclass(frozen=True, slots=True)
class Shape:
    """What of a request decides which kernels (and signatures) a planner runs: the map
    kind; a graph's kind of node ids (integers are looked up by compiled code, others in
    a dict) and whether its nodes have positions (the A* heuristic, the poses); the body
    a body planner checks (radius, footprint polygon or None)."""

    kind: str
    int_ids: bool = True
    positions: bool = True
    radius: float = 0.0
    footprint: np.ndarray | None = None

    @classmethod
    def of(cls, request: PlanRequest) -> Shape:
        spec, robot = request.map, request.robot
        if isinstance(spec, GraphMap):
            # Judged by the first node: positions are given for every node or for none,
            # and ids mixing integers and strings are rare.
            nodes = spec.nodes
            if isinstance(nodes, BaseModel):  # columns
                first_id, x = nodes.id if isinstance(nodes.id, str) else nodes.id[:1], nodes.x
                int_ids = isinstance(first_id, str) or _ints(first_id)
            else:
                int_ids = _ints([node["id"] for node in nodes[:1]])
                x = nodes[0].get("x") if nodes else None
            return cls("graph", int_ids=int_ids, positions=x is not None)
        return cls("grid", radius=robot.radius, footprint=robot.footprint_array)


def _ints(ids: list | np.ndarray) -> bool:
    if isinstance(ids, np.ndarray):  # rows read by the wire scanner: int64 ids
        return ids.dtype == np.int64
    return all(isinstance(i, int) and not isinstance(i, bool) for i in ids)


def _tiny_problem(shape: Shape) -> Problem:
    if shape.kind == "graph":
        ids = [0, 1] if shape.int_ids else ["a", "b"]
        xy = np.zeros((2, 2)) if shape.positions else np.full((2, 2), np.nan)
        graph = Graph.from_edges(ids, xy, [(0, 1, 1.0)], directed=False)
        return GraphProblem(graph, graph.index_of(ids[0]), graph.index_of(ids[1]))
    cost = np.zeros((4, 4), dtype=np.uint8)
    cost[1, 1] = 254
    grid = Grid(cost)
    return GridProblem(
        grid,
        grid.traversable(),
        (0, 0),
        (3, 3),
        radius=shape.radius,
        footprint=shape.footprint,
    )


def _shapes(spec: PlannerSpec) -> list[Shape]:
    """Every shape of request ``spec`` accepts, as far as its kernels go."""
    shapes = [Shape(kind) for kind in sorted(spec.map_kinds)]
    if spec.capabilities.body and "grid" in spec.map_kinds:
        shapes.append(Shape("grid", footprint=FOOTPRINT))
    return shapes


def warm_planner(
    spec: PlannerSpec,
    options: PlannerOptions | None = None,
    *,
    shapes: Iterable[Shape] | None = None,
) -> list[tuple[Problem, PlannerOutput]]:
    """Load the kernels ``spec`` runs with ``options`` (its defaults if None) on tiny
    problems of the request ``shapes`` given (every shape it accepts if None; a map kind
    it does not accept is skipped). Returns the problems it solved with their outputs,
    from which a caller can build results (the result kernels)."""
    options = options if options is not None else spec.options()
    solved = []
    for shape in _shapes(spec) if shapes is None else shapes:
        if shape.kind not in spec.map_kinds:
            continue  # the plan itself will refuse the map
        problem = _tiny_problem(shape)
        with contextlib.suppress(PlanningFailure):  # compiled all the same
            solved.append((problem, spec.solve(problem, options, Termination.after(60_000, 10**9))))
    return solved


def _warm_base64() -> None:
    decode_base64("AAAA")


def _warm_occupancy_lookup() -> None:
    byte = np.zeros(1, dtype=np.uint8)
    lookup_cells(byte, byte, np.ones(1, dtype=np.uint8), byte.copy())


def warm_map_decoding(spec: MapSpec) -> None:
    """Load the kernels decoding ``spec`` runs: base64 for what it sends as base64 text
    (an image, raster data, graph columns), the occupancy lookup for occupancy bytes."""
    texts = [getattr(spec, "image", None), getattr(spec, "data", None)]
    for side in (getattr(spec, "nodes", None), getattr(spec, "edges", None)):
        if isinstance(side, BaseModel):  # columns: each a list or base64 text
            texts.extend(vars(side).values())
    if any(isinstance(text, str) for text in texts):
        _warm_base64()
    if spec.kind in ("occupancy_grid", "ros_occupancy_grid") and isinstance(spec.data, str):
        _warm_occupancy_lookup()


def warm_every_planner() -> None:
    _warm_base64()  # map decoding: base64 and the occupancy lookup
    _warm_occupancy_lookup()
    for spec in registry.all_planners():
        warm_planner(spec)


def kernel_states() -> list[KernelState]:
    """Every compiled kernel of ``wayplan.kernels``: whether the numba cache on disk has
    it, and how many signatures this process loaded from that cache or compiled."""
    from numba.core.registry import CPUDispatcher

    states = []
    for module_info in pkgutil.iter_modules(kernels.__path__):
        module = importlib.import_module(f"{kernels.__name__}.{module_info.name}")
        for name, kernel in sorted(vars(module).items()):
            if (
                not isinstance(kernel, CPUDispatcher)
                or kernel.py_func.__module__ != module.__name__
            ):
                continue  # not a kernel, or one imported from another module
            stats = kernel.stats  # numba's own counters; cache_path is where its files go
            # numba names the index "<module>.<function>-<line>.py<version>.nbi".
            index = f"{module_info.name}.{kernel.py_func.__qualname__}-*.nbi"
            states.append(
                KernelState(
                    module=module_info.name,
                    kernel=name,
                    cache_dir=str(stats.cache_path),
                    cached=any(Path(stats.cache_path).glob(index)),
                    loaded_from_cache=sum(stats.cache_hits.values()),
                    compiled=sum(stats.cache_misses.values()),
                )
            )
    return states
