"""Grassfire: a breadth-first wavefront of hop counts from the goal, and its descent.

State slots: ``state[0]`` queue head, ``state[1]`` queue tail (cells queued).
"""

from numba import njit

from wayplan.kernels.config import BLOCKED, EXHAUSTED, FOUND, JIT_NO_NRT, RUNNING
from wayplan.kernels.neighbours import move_allowed


@njit(**JIT_NO_NRT)
def wavefront_slice(
    cells, offsets, side_a, side_b, diagonal_rule, stop_at, dist, queue, state, budget
):
    """Grow the wavefront by up to ``budget`` cells; stops as soon as ``stop_at`` (the
    start, or -1 for the whole map) has its distance: every nearer ring is then done."""
    head = state[0]
    tail = state[1]
    moves = offsets.shape[0]
    steps = 0
    while head < tail:
        if steps >= budget:
            state[0] = head
            state[1] = tail
            return RUNNING
        cell = queue[head]
        if stop_at >= 0 and dist[stop_at] >= 0:
            state[0] = head
            state[1] = tail
            return FOUND
        head += 1
        steps += 1
        d = dist[cell] + 1
        for k in range(moves):
            nxt = cell + offsets[k]
            if cells[nxt] == BLOCKED or dist[nxt] >= 0:
                continue
            if not move_allowed(cells, cell, k, side_a, side_b, diagonal_rule):
                continue
            dist[nxt] = d
            queue[tail] = nxt
            tail += 1
    state[0] = head
    state[1] = tail
    if stop_at >= 0 and dist[stop_at] < 0:
        return EXHAUSTED
    return FOUND


@njit(**JIT_NO_NRT)
def descend(cells, offsets, side_a, side_b, diagonal_rule, dist, start, out):
    """Follow strictly decreasing hop counts from ``start`` to the goal (distance 0).

    Among neighbours one hop closer it takes the first in move order, orthogonal
    before diagonal, so the path is deterministic. Returns the path length."""
    n = 0
    cell = start
    out[n] = cell
    n += 1
    moves = offsets.shape[0]
    while dist[cell] > 0:
        want = dist[cell] - 1
        for k in range(moves):
            nxt = cell + offsets[k]
            if dist[nxt] == want and move_allowed(cells, cell, k, side_a, side_b, diagonal_rule):
                cell = nxt
                break
        out[n] = cell
        n += 1
    return n
