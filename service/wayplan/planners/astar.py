"""A* with f = g + epsilon * h, and Dijkstra as A* with h = 0, on grids and graphs."""

from __future__ import annotations

import math
from dataclasses import replace
from enum import StrEnum

import numpy as np
from pydantic import Field, model_validator

from wayplan.errors import PlanningFailure
from wayplan.graph import Graph
from wayplan.kernels import config as kc
from wayplan.kernels.buckets import (
    OVERFLOW,
    bucket_buffers,
    bucket_dijkstra_slice,
    bucket_ring,
    bucket_start,
)
from wayplan.kernels.graph_search import (
    graph_buffers,
    graph_path,
    graph_search_slice,
    min_cost_per_metre,
)
from wayplan.kernels.heap import compact
from wayplan.kernels.search import (
    grid_heuristic,
    grid_search_slice,
    search_buffers,
    search_start,
    trace_came_cells,
)
from wayplan.planners.base import GraphProblem, GridProblem, PlannerOutput, Problem, Termination
from wayplan.planners.grid_layout import GridMoveOptions, PaddedGrid, run_sliced
from wayplan.planners.registry import Capabilities, register


class Heuristic(StrEnum):
    octile = "octile"
    euclidean = "euclidean"
    manhattan = "manhattan"
    chebyshev = "chebyshev"
    zero = "zero"


HEURISTIC_CODES = {
    Heuristic.zero: kc.H_ZERO,
    Heuristic.octile: kc.H_OCTILE,
    Heuristic.euclidean: kc.H_EUCLIDEAN,
    Heuristic.manhattan: kc.H_MANHATTAN,
    Heuristic.chebyshev: kc.H_CHEBYSHEV,
}


class AStarOptions(GridMoveOptions):
    epsilon: float = Field(
        1.0,
        ge=1.0,
        le=100.0,
        allow_inf_nan=False,
        description="heuristic weight; the path costs at most epsilon times the optimum",
    )
    heuristic: Heuristic = Field(
        Heuristic.octile,
        description="grids: distance to the goal in cells (octile is exact on an open "
        "8-connected grid; manhattan suits 4-connected grids). Graphs: any value but 'zero' "
        "uses straight-line distance between node positions, scaled to stay admissible",
    )

    @model_validator(mode="after")
    def _admissible(self) -> AStarOptions:
        # A diagonal step costs sqrt(2) but manhattan counts it as 2, so it overestimates
        # and the epsilon bound (and optimality at epsilon = 1) would not hold.
        if self.heuristic == Heuristic.manhattan and self.connectivity == 8:
            raise ValueError(
                "manhattan overestimates on an 8-connected grid; use octile, or connectivity 4"
            )
        return self


class DijkstraOptions(GridMoveOptions):
    pass


def _search_grid(
    problem: GridProblem,
    options: GridMoveOptions,
    weight: float,
    kind: int,
    termination: Termination,
) -> PlannerOutput:
    grid = PaddedGrid.build(problem, options)
    work, came = _grid_search_arrays(grid)
    g, hk, hid, state = search_buffers(grid.size, grid.size + 8, g_unset=0.0)
    (sx, sy), (gx, gy) = problem.start, problem.goal
    search_start(grid.start, weight * grid_heuristic(kind, sx - gx, sy - gy), g, hk, hid, state)

    def step(budget: int) -> int:
        status = grid_search_slice(
            work,
            grid.cost_per_unit,
            grid.width,
            grid.offsets,
            grid.move_dx,
            grid.move_dy,
            grid.lengths,
            grid.side_a,
            grid.side_b,
            grid.diagonal_rule,
            grid.goal,
            weight,
            kind,
            g,
            came,
            hk,
            hid,
            state,
            budget,
        )
        if status == kc.HEAP_FULL:  # rare: more heap entries than cells
            state[0] = compact(hk, hid, int(state[0]), work)
            return kc.RUNNING  # the next slice goes on
        return status

    run_sliced(step, lambda: int(state[1]), termination, "search")
    return _grid_output(grid, g, came, int(state[1]))


def _grid_search_arrays(grid: PaddedGrid) -> tuple[np.ndarray, np.ndarray]:
    """The search's own copy of the cells (it marks expanded ones CLOSED) and its
    ``came`` array (only reached cells' entries are ever read, so it starts empty)."""
    return grid.cells.copy(), np.empty(grid.size, dtype=np.uint8)


def _grid_output(grid: PaddedGrid, g: np.ndarray, came: np.ndarray, expanded: int) -> PlannerOutput:
    cells = trace_came_cells(
        came, grid.offsets, grid.move_dx, grid.move_dy, grid.start, grid.goal, grid.width
    )
    return PlannerOutput(expanded=expanded, cells=cells, cost=float(g[grid.goal]))


def _bucket_dijkstra_grid(
    problem: GridProblem, options: GridMoveOptions, termination: Termination
) -> PlannerOutput:
    """Dijkstra with a bucket queue; falls back to the heap search when the cost scale
    needs too many buckets or a bucket overflows."""
    ring = bucket_ring(problem.cost_scale)
    if ring is None:
        return _search_grid(problem, options, 0.0, kc.H_ZERO, termination)
    grid = PaddedGrid.build(problem, options)
    work, came = _grid_search_arrays(grid)
    g = np.zeros(grid.size)
    queue_cell, heads, tails, state = bucket_buffers(ring, *problem.traversable.shape)
    bucket_start(grid.start, queue_cell, tails, state)

    def step(budget: int) -> int:
        status = bucket_dijkstra_slice(
            work,
            grid.cost_per_unit,
            grid.offsets,
            grid.lengths,
            grid.side_a,
            grid.side_b,
            grid.diagonal_rule,
            grid.goal,
            g,
            came,
            queue_cell,
            heads,
            tails,
            state,
            budget,
        )
        if status == OVERFLOW:
            raise _BucketOverflow
        return status

    try:
        run_sliced(step, lambda: int(state[2]), termination, "search")
    except _BucketOverflow:
        # The heap search starts over; it gets what is left of the expansion budget
        # (the deadline is shared) and reports the expansions of both runs.
        spent = int(state[2])
        rest = replace(termination, max_expansions=max(1, termination.max_expansions - spent))
        try:
            output = _search_grid(problem, options, 0.0, kc.H_ZERO, rest)
        except PlanningFailure as failure:
            failure.expanded += spent
            raise
        output.expanded += spent
        return output
    return _grid_output(grid, g, came, int(state[2]))


class _BucketOverflow(Exception):
    pass


def graph_heuristic_scale(graph: Graph, epsilon: float) -> float:
    """epsilon * kappa, kappa the smallest cost per metre over all edges: then
    kappa * straight-line distance to the goal never overestimates (and is consistent),
    whatever the edges cost. 0 (Dijkstra) when nodes have no positions or no edge has a
    length."""
    if not graph.has_positions or graph.weights.size == 0:
        return 0.0
    kappa = min_cost_per_metre(graph.indptr, graph.indices, graph.weights, graph.xy)
    return epsilon * kappa if math.isfinite(kappa) else 0.0


def _search_graph(problem: GraphProblem, h_scale: float, termination: Termination) -> PlannerOutput:
    graph = problem.graph
    g, parent, closed, hk, hid, state = graph_buffers(graph.nodes, graph.indices.size)
    start_key = h_scale * float(np.hypot(*(graph.xy[problem.start] - graph.xy[problem.goal])))
    search_start(problem.start, start_key if h_scale > 0 else 0.0, g, hk, hid, state)

    def step(budget: int) -> int:
        return graph_search_slice(
            graph.indptr,
            graph.indices,
            graph.weights,
            graph.xy,
            problem.goal,
            h_scale,
            g,
            parent,
            closed,
            hk,
            hid,
            state,
            budget,
        )

    run_sliced(step, lambda: int(state[1]), termination, "search")
    return PlannerOutput(
        expanded=int(state[1]),
        nodes=graph_path(parent, problem.start, problem.goal),
        cost=float(g[problem.goal]),
    )


@register(
    "astar",
    description="A* search, f = g + epsilon*h: optimal at epsilon 1, at most epsilon times "
    "the optimum above it, with fewer expansions",
    options=AStarOptions,
    map_kinds={"grid", "graph"},
    capabilities=Capabilities(optimal=True, complete=True),
)
def astar(problem: Problem, options: AStarOptions, termination: Termination) -> PlannerOutput:
    if isinstance(problem, GraphProblem):
        scale = (
            0.0
            if options.heuristic == Heuristic.zero
            else graph_heuristic_scale(problem.graph, options.epsilon)
        )
        return _search_graph(problem, scale, termination)
    return _search_grid(
        problem, options, options.epsilon, HEURISTIC_CODES[options.heuristic], termination
    )


@register(
    "dijkstra",
    description="Dijkstra's algorithm (A* with h = 0): optimal, expands everything nearer "
    "than the goal; on grids it uses an O(1) bucket queue",
    options=DijkstraOptions,
    map_kinds={"grid", "graph"},
    capabilities=Capabilities(optimal=True, complete=True),
)
def dijkstra(problem: Problem, options: DijkstraOptions, termination: Termination) -> PlannerOutput:
    if isinstance(problem, GraphProblem):
        return _search_graph(problem, 0.0, termination)
    return _bucket_dijkstra_grid(problem, options, termination)
