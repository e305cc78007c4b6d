"""Best-first search (A*, weighted A*, Dijkstra) on a CSR graph.

The graph is ``indptr``/``indices``/``weights``: node ``u``'s edges are
``indices[indptr[u]:indptr[u+1]]``. The heuristic is ``weight * kappa * |xy[u] - xy[goal]|``
computed when a node is pushed (no per-node array): with ``kappa`` the smallest cost per
metre over all edges (:func:`min_cost_per_metre`) it never exceeds the true remaining
cost and is consistent, so at ``weight`` 1 the path is optimal and no node is reopened;
``weight`` 0 is Dijkstra. Heap keys carry the same tie-break as the grid search
(:data:`~wayplan.kernels.search.TIE_BREAK`).

State slots: ``state[0]`` heap size, ``state[1]`` expansions so far. The heap holds one
entry per edge relaxation at most (+1 for the start), so it never needs compacting.
"""

import math

import numpy as np
from numba import njit

from wayplan.kernels.config import EXHAUSTED, FOUND, JIT, JIT_NO_NRT, RUNNING
from wayplan.kernels.heap import pop, push
from wayplan.kernels.search import TIE_BREAK, search_buffers


@njit(**JIT_NO_NRT)
def min_cost_per_metre(indptr, indices, weights, xy):
    """The smallest ``cost / length`` over edges of positive length; inf if there is
    none (then no straight-line heuristic applies)."""
    kappa = math.inf
    for u in range(indptr.shape[0] - 1):
        ux = xy[u, 0]
        uy = xy[u, 1]
        for e in range(indptr[u], indptr[u + 1]):
            v = indices[e]
            length = math.hypot(xy[v, 0] - ux, xy[v, 1] - uy)
            if length > 0.0:
                kappa = min(kappa, weights[e] / length)
    return kappa


@njit(**JIT_NO_NRT)
def graph_search_slice(
    indptr,
    indices,
    weights,
    xy,  # n x 2 node positions (read only when h_scale > 0)
    goal,
    h_scale,  # weight * kappa; 0 for Dijkstra
    g,  # float64 per node, inf = not reached
    parent,  # int64 per node, -1 = none
    closed,  # uint8 per node
    hk,
    hid,
    state,
    budget,
):
    size = state[0]
    expanded = state[1]
    h_weight = h_scale * (1.0 + TIE_BREAK)
    use_h = h_scale > 0.0
    gx = xy[goal, 0]
    gy = xy[goal, 1]
    steps = 0
    while True:
        if size == 0:
            state[0] = 0
            state[1] = expanded
            return EXHAUSTED
        if steps >= budget:
            break
        node, size = pop(hk, hid, size)
        if closed[node]:
            continue  # an older entry of a node already expanded
        closed[node] = 1
        expanded += 1
        steps += 1
        if node == goal:
            state[0] = size
            state[1] = expanded
            return FOUND
        g_node = g[node]
        for e in range(indptr[node], indptr[node + 1]):
            nxt = indices[e]
            if closed[nxt]:
                continue
            g_new = g_node + weights[e]
            if g_new < g[nxt]:
                g[nxt] = g_new
                parent[nxt] = node
                key = g_new
                if use_h:
                    key += h_weight * math.hypot(xy[nxt, 0] - gx, xy[nxt, 1] - gy)
                size = push(hk, hid, size, key, nxt)
    state[0] = size
    state[1] = expanded
    return RUNNING


@njit(**JIT)
def graph_path(parent, start, goal):
    """The node indices start -> goal of a finished search."""
    n = 1
    node = goal
    while node != start:
        node = parent[node]
        n += 1
    path = np.empty(n, dtype=np.int64)
    node = goal
    for i in range(n - 1, -1, -1):
        path[i] = node
        node = parent[node]
    return path


def graph_buffers(nodes: int, edges: int):
    """Fresh per-call buffers: g (inf), parent (-1), closed (0), a heap of one slot per
    edge + 1, zeroed state."""
    g, hk, hid, state = search_buffers(nodes, edges + 1, g_unset=np.inf)
    parent = np.full(nodes, -1, dtype=np.int64)
    closed = np.zeros(nodes, dtype=np.uint8)
    return g, parent, closed, hk, hid, state
