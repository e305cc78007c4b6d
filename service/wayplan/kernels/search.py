"""Best-first search (A*, weighted A*, Dijkstra) on padded grids and on CSR graphs.

State slots: ``state[0]`` heap size, ``state[1]`` expansions so far,
``state[2]`` the cell/node that ended the search (goal) or -1.
"""

import math

import numpy as np
from numba import njit

from wayplan.kernels.config import (
    EXHAUSTED,
    FOUND,
    H_CHEBYSHEV,
    H_EUCLIDEAN,
    H_MANHATTAN,
    H_OCTILE,
    JIT,
    RUNNING,
)
from wayplan.kernels.heap import pop, push_or_decrease
from wayplan.kernels.neighbours import move_allowed

_SQRT2_MINUS_1 = math.sqrt(2.0) - 1.0


@njit(inline="always", **JIT)
def grid_heuristic(kind, cell, padded_width, goal_x, goal_y):
    dx = abs(cell % padded_width - goal_x)
    dy = abs(cell // padded_width - goal_y)
    if kind == H_OCTILE:
        return max(dx, dy) + _SQRT2_MINUS_1 * min(dx, dy)
    if kind == H_EUCLIDEAN:
        return math.sqrt(dx * dx + dy * dy)
    if kind == H_MANHATTAN:
        return float(dx + dy)
    if kind == H_CHEBYSHEV:
        return float(max(dx, dy))
    return 0.0


@njit(**JIT)
def grid_search_start(start, g, f, heap, pos, state, weight, kind, padded_width, goal):
    """Seed the open list with ``start``; ``goal < 0`` searches the whole component."""
    g[start] = 0.0
    if goal >= 0:
        f[start] = weight * grid_heuristic(
            kind, start, padded_width, goal % padded_width, goal // padded_width
        )
    else:
        f[start] = 0.0
    state[0] = push_or_decrease(heap, pos, f, g, 0, start)
    state[1] = 0
    state[2] = -1


@njit(**JIT)
def grid_search_slice(
    passable,  # uint8, padded flat grid, 1 where a cell may be entered
    factor,  # float64, per-cell multiplier of a step into it
    padded_width,
    offsets,
    lengths,
    side_a,
    side_b,
    diagonal_rule,
    goal,  # padded index, or -1 for a full Dijkstra sweep
    weight,  # epsilon: f = g + weight * h
    kind,  # heuristic code
    g,
    f,
    parent,
    closed,
    heap,
    pos,
    state,
    budget,
):
    size = state[0]
    expanded = state[1]
    goal_x = goal % padded_width if goal >= 0 else 0
    goal_y = goal // padded_width if goal >= 0 else 0
    use_h = goal >= 0 and kind != 0 and weight > 0.0
    moves = offsets.shape[0]
    steps = 0
    status = RUNNING
    while True:
        if size == 0:
            status = EXHAUSTED
            break
        if steps >= budget:
            break
        cell = pop(heap, pos, f, g, size)
        size -= 1
        closed[cell] = 1
        expanded += 1
        steps += 1
        if cell == goal:
            state[2] = cell
            status = FOUND
            break
        g_cell = g[cell]
        for k in range(moves):
            nxt = cell + offsets[k]
            if passable[nxt] == 0 or closed[nxt] != 0:
                continue
            if not move_allowed(passable, cell, k, side_a, side_b, diagonal_rule):
                continue
            g_new = g_cell + lengths[k] * factor[nxt]
            if g_new < g[nxt]:
                g[nxt] = g_new
                parent[nxt] = cell
                if use_h:
                    f[nxt] = g_new + weight * grid_heuristic(
                        kind, nxt, padded_width, goal_x, goal_y
                    )
                else:
                    f[nxt] = g_new
                size = push_or_decrease(heap, pos, f, g, size, nxt)
    state[0] = size
    state[1] = expanded
    return status


@njit(**JIT)
def graph_search_start(start, g, f, heap, pos, state, h):
    g[start] = 0.0
    f[start] = h[start]
    state[0] = push_or_decrease(heap, pos, f, g, 0, start)
    state[1] = 0
    state[2] = -1


@njit(**JIT)
def graph_search_slice(indptr, indices, weights, goal, h, g, f, parent, closed, heap, pos,
                       state, budget):
    """A* on a CSR graph; ``h`` is a precomputed (consistent) heuristic per node."""
    size = state[0]
    expanded = state[1]
    steps = 0
    status = RUNNING
    while True:
        if size == 0:
            status = EXHAUSTED
            break
        if steps >= budget:
            break
        node = pop(heap, pos, f, g, size)
        size -= 1
        closed[node] = 1
        expanded += 1
        steps += 1
        if node == goal:
            state[2] = node
            status = FOUND
            break
        for e in range(indptr[node], indptr[node + 1]):
            nxt = indices[e]
            if closed[nxt] != 0:
                continue
            g_new = g[node] + weights[e]
            if g_new < g[nxt]:
                g[nxt] = g_new
                parent[nxt] = node
                f[nxt] = g_new + h[nxt]
                size = push_or_decrease(heap, pos, f, g, size, nxt)
    state[0] = size
    state[1] = expanded
    return status


@njit(**JIT)
def trace_parents(parent, goal, out):
    """Write the chain goal -> start into ``out``; returns its length."""
    n = 0
    node = goal
    while node >= 0:
        out[n] = node
        n += 1
        node = parent[node]
    return n


def empty_search_arrays(n: int):
    """Fresh per-call buffers for a search over ``n`` cells or nodes."""
    g = np.full(n, np.inf)
    f = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.uint8)
    heap = np.empty(n, dtype=np.int64)
    pos = np.full(n, -1, dtype=np.int64)
    state = np.zeros(3, dtype=np.int64)
    return g, f, parent, closed, heap, pos, state
