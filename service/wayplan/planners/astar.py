"""A* with f = g + epsilon * h, and Dijkstra as A* with h = 0, on grids and graphs."""

from __future__ import annotations

from dataclasses import replace
from enum import StrEnum

import numpy as np
from pydantic import Field, model_validator

from wayplan.errors import PlanningFailure
from wayplan.kernels import config as kc
from wayplan.kernels.buckets import (
    OVERFLOW,
    bucket_buffers,
    bucket_dijkstra_slice,
    bucket_ring,
    bucket_start,
)
from wayplan.kernels.search import (
    graph_search_slice,
    grid_heuristic,
    grid_search_slice,
    search_buffers,
    search_start,
    trace_came,
    trace_parents,
)
from wayplan.planners.base import GraphProblem, GridProblem, PlannerOutput, Problem, Termination
from wayplan.planners.grid_layout import GridMoveOptions, PaddedGrid, run_sliced
from wayplan.planners.registry import register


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
        return grid_search_slice(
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

    run_sliced(step, lambda: int(state[1]), termination, "search")
    return _grid_output(grid, g, came, int(state[1]))


def _grid_search_arrays(grid: PaddedGrid) -> tuple[np.ndarray, np.ndarray]:
    """The search's own copy of the cells (it marks expanded ones CLOSED) and its
    ``came`` array (only reached cells' entries are ever read, so it starts empty)."""
    return grid.cells.copy(), np.empty(grid.size, dtype=np.uint8)


def _grid_output(grid: PaddedGrid, g: np.ndarray, came: np.ndarray, expanded: int) -> PlannerOutput:
    chain = trace_came(came, grid.offsets, grid.start, grid.goal)
    cells = grid.to_cells(chain, reverse=True)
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


def admissible_graph_heuristic(problem: GraphProblem) -> np.ndarray:
    """kappa * straight-line distance to the goal, with kappa the smallest cost per metre
    over all edges: then h(u) - h(v) <= cost(u, v) for every edge, so h is consistent."""
    graph = problem.graph
    n = graph.nodes
    if not graph.has_positions or graph.weights.size == 0:
        return np.zeros(n)
    src = np.repeat(np.arange(n), np.diff(graph.indptr))
    lengths = np.hypot(*(graph.xy[graph.indices] - graph.xy[src]).T)
    moving = lengths > 0
    if not moving.any():
        return np.zeros(n)
    kappa = float(np.min(graph.weights[moving] / lengths[moving]))
    return kappa * np.hypot(*(graph.xy - graph.xy[problem.goal]).T)


def _search_graph(problem: GraphProblem, h: np.ndarray, termination: Termination) -> PlannerOutput:
    graph = problem.graph
    g, hk, hid, state = search_buffers(graph.nodes, graph.indices.size + 1, g_unset=np.inf)
    parent = np.full(graph.nodes, -1, dtype=np.int64)
    closed = np.zeros(graph.nodes, dtype=np.uint8)
    search_start(problem.start, float(h[problem.start]), g, hk, hid, state)

    def step(budget: int) -> int:
        return graph_search_slice(
            graph.indptr,
            graph.indices,
            graph.weights,
            problem.goal,
            h,
            g,
            parent,
            closed,
            hk,
            hid,
            state,
            budget,
        )

    run_sliced(step, lambda: int(state[1]), termination, "search")
    chain = np.empty(graph.nodes, dtype=np.int64)
    n = trace_parents(parent, problem.goal, chain)
    return PlannerOutput(
        expanded=int(state[1]), nodes=chain[:n][::-1].tolist(), cost=float(g[problem.goal])
    )


@register(
    "astar",
    description="A* search, f = g + epsilon*h: optimal at epsilon 1, at most epsilon times "
    "the optimum above it, with fewer expansions",
    options=AStarOptions,
    map_kinds={"grid", "graph"},
)
def astar(problem: Problem, options: AStarOptions, termination: Termination) -> PlannerOutput:
    if isinstance(problem, GraphProblem):
        h = (
            np.zeros(problem.graph.nodes)
            if options.heuristic == Heuristic.zero
            else options.epsilon * admissible_graph_heuristic(problem)
        )
        return _search_graph(problem, h, termination)
    return _search_grid(
        problem, options, options.epsilon, HEURISTIC_CODES[options.heuristic], termination
    )


@register(
    "dijkstra",
    description="Dijkstra's algorithm (A* with h = 0): optimal, expands everything nearer "
    "than the goal; on grids it uses an O(1) bucket queue",
    options=DijkstraOptions,
    map_kinds={"grid", "graph"},
)
def dijkstra(problem: Problem, options: DijkstraOptions, termination: Termination) -> PlannerOutput:
    if isinstance(problem, GraphProblem):
        return _search_graph(problem, np.zeros(problem.graph.nodes), termination)
    return _bucket_dijkstra_grid(problem, options, termination)
