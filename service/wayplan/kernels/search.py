"""Best-first search (A*, weighted A*, Dijkstra) on padded grids (CSR graphs:
:mod:`wayplan.kernels.graph_search`).

State slots: ``state[0]`` heap size, ``state[1]`` expansions so far. In a grid search
``g`` starts as zeros (calloc: no pass over memory) and 0 means "not reached": every
step costs at least 1, so only the start has g = 0 and it is expanded first. Expanded
cells are marked CLOSED in the search's own padded cell array.

A grid search records, per reached cell, the direction it was reached from (one
byte in ``came``, written with its g); ``trace_came`` walks those back from the goal.
A byte per improvement is cheaper than an 8-byte parent index, and the walk back is
a plain chain instead of re-deriving each predecessor from g.

Heap keys are ``g + weight * (1 + TIE_BREAK) * h``: among equal f the node nearer the
goal (larger g) comes first, which on open maps sends A* straight at the goal. It
makes the search weighted A* with epsilon 1 + 2**-40, so a path can exceed the
optimum by at most 1e-12 relative (far below the scenarios' printed precision).
With a consistent heuristic a node is never reopened.

The expansion loop allocates nothing, so it is compiled without reference counting
(about a quarter of its time on long paths): when its heap fills it returns HEAP_FULL,
and the caller compacts the heap (``heap.compact`` allocates) and calls it again.
"""

import math

import numpy as np
from numba import njit

from wayplan.kernels.config import (
    CLOSED,
    EXHAUSTED,
    FOUND,
    H_CHEBYSHEV,
    H_EUCLIDEAN,
    H_MANHATTAN,
    H_OCTILE,
    HEAP_FULL,
    JIT,
    JIT_NO_NRT,
    RUNNING,
)
from wayplan.kernels.heap import pop, push, replace_top
from wayplan.kernels.layout import put_cell
from wayplan.kernels.neighbours import move_allowed

_SQRT2_MINUS_1 = math.sqrt(2.0) - 1.0
TIE_BREAK = 2.0**-40


@njit(inline="always", **JIT)
def grid_heuristic(kind, dx, dy):
    dx = abs(dx)
    dy = abs(dy)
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
def search_start(start, key, g, hk, hid, state):
    g[start] = 0.0
    state[0] = push(hk, hid, 0, key, start)
    state[1] = 0


@njit(**JIT_NO_NRT)
def grid_search_slice(
    cells,  # uint8 padded flat grid: entry cost 0..252, BLOCKED, or CLOSED (written here)
    cost_per_unit,  # cost_scale / 252: a step into cost c is length * (1 + c * this)
    padded_width,
    offsets,
    move_dx,
    move_dy,
    lengths,
    side_a,
    side_b,
    diagonal_rule,
    goal,  # padded index, or -1 for a full Dijkstra sweep
    weight,  # epsilon: f = g + weight * h
    kind,  # heuristic code
    g,
    came,  # uint8 per padded cell: the move that last improved its g (written here)
    hk,
    hid,
    state,
    budget,
):
    size = state[0]
    expanded = state[1]
    capacity = hid.shape[0]
    goal_x = goal % padded_width if goal >= 0 else 0
    goal_y = goal // padded_width if goal >= 0 else 0
    use_h = goal >= 0 and kind != 0 and weight > 0.0
    h_weight = weight * (1.0 + TIE_BREAK)
    moves = offsets.shape[0]
    steps = 0
    # The best successor of the last expansion waits outside the heap: if no heap
    # entry beats it, it is expanded next without a push and a pop. On open ground
    # that is about a third of all expansions.
    best = -1
    best_key = 0.0
    while True:
        if steps >= budget or size + moves > capacity:
            if best >= 0:
                size = push(hk, hid, size, best_key, best)
            if steps < budget:  # no room for an expansion's pushes
                state[0] = size
                state[1] = expanded
                return HEAP_FULL
            break
        if best >= 0 and (size == 0 or best_key <= hk[0]):
            cell = best
            best = -1
        elif best >= 0:
            # The heap's top beats it: the top comes out and it goes in, in one pass.
            cell = replace_top(hk, hid, size, best_key, best)
            best = -1
        else:
            if size == 0:
                state[0] = 0
                state[1] = expanded
                return EXHAUSTED
            cell, size = pop(hk, hid, size)
        if cells[cell] == CLOSED:
            continue  # an older entry of a node already expanded
        cells[cell] = CLOSED
        expanded += 1
        steps += 1
        if cell == goal:
            state[0] = size
            state[1] = expanded
            return FOUND
        g_cell = g[cell]
        cy = cell // padded_width
        cx = cell - cy * padded_width - goal_x
        cy -= goal_y
        for k in range(moves):
            nxt = cell + offsets[k]
            c = cells[nxt]
            if c >= CLOSED:
                continue  # blocked or already expanded
            if not move_allowed(cells, cell, k, side_a, side_b, diagonal_rule):
                continue
            g_new = g_cell + lengths[k] * (1.0 + c * cost_per_unit)
            g_old = g[nxt]
            if g_old == 0.0 or g_new < g_old:
                g[nxt] = g_new
                came[nxt] = k
                key = g_new
                if use_h:
                    key += h_weight * grid_heuristic(kind, cx + move_dx[k], cy + move_dy[k])
                if best < 0:
                    best = nxt
                    best_key = key
                elif key < best_key:
                    size = push(hk, hid, size, best_key, best)
                    best = nxt
                    best_key = key
                else:
                    size = push(hk, hid, size, key, nxt)
    state[0] = size
    state[1] = expanded
    return RUNNING


@njit(inline="always", **JIT)
def _came_length(came, offsets, start, goal):
    n = 1
    cell = goal
    while cell != start:
        cell -= offsets[came[cell]]
        n += 1
    return n


@njit(**JIT)
def trace_came(came, offsets, start, goal):
    """The padded indices goal -> start of a finished grid search's path: each cell's
    predecessor is ``cell - offsets[came[cell]]``. Every link was written with its
    cell's final g (a cell is improved only while open, and its predecessor was
    closed then), so the path's cost is ``g[goal]``."""
    n = _came_length(came, offsets, start, goal)
    chain = np.empty(n, dtype=np.int64)
    cell = goal
    for i in range(n):
        chain[i] = cell
        if i + 1 < n:
            cell -= offsets[came[cell]]
    return chain


@njit(**JIT)
def trace_came_cells(came, offsets, move_dx, move_dy, start, goal, padded_width):
    """:func:`trace_came`'s path as ``(n, 2)`` map cells ``[x, y]``, start first. The
    walk back (a chain of dependent loads) is made once, keeping each step's direction;
    the cells then follow forwards from the start by the directions' moves."""
    directions = np.empty(came.shape[0], dtype=np.uint8)  # a path visits a cell once
    n = 0
    cell = goal
    while cell != start:
        d = came[cell]
        directions[n] = d
        n += 1
        cell -= offsets[d]
    cells = np.empty((n + 1, 2), dtype=np.int64)
    put_cell(cells, 0, start, padded_width)
    x, y = cells[0, 0], cells[0, 1]
    for i in range(1, n + 1):
        d = directions[n - i]
        x += move_dx[d]
        y += move_dy[d]
        cells[i, 0] = x
        cells[i, 1] = y
    return cells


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


def search_buffers(nodes: int, heap_capacity: int, *, g_unset: float):
    """Fresh per-call buffers: g filled with ``g_unset`` (0.0 for grids, inf for
    graphs), an empty heap, zeroed state."""
    g = np.zeros(nodes) if g_unset == 0.0 else np.full(nodes, g_unset)
    hk = np.empty(heap_capacity, dtype=np.float64)
    hid = np.empty(heap_capacity, dtype=np.int64)
    state = np.zeros(2, dtype=np.int64)
    return g, hk, hid, state
