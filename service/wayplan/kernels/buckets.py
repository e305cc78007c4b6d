"""Dijkstra on a padded grid with a bucket queue instead of a heap.

Every grid step costs at least 1 (length >= 1, cost factor >= 1), so with buckets
one unit of g wide, a cell taken from the lowest non-empty bucket can never be
improved by another cell of that bucket: each bucket's cells are final and can be
expanded in any order. First-in first-out within a bucket keeps the wavefront's
memory access as local as a BFS; every queue operation is O(1).

The buckets are a ring of ``ring`` fixed-size circular queues (ring > the largest
step cost, so the ring never wraps onto the bucket being expanded). An improved
cell is queued again and its older entry skipped (its stored g no longer matches).
If a queue would overflow the kernel returns OVERFLOW and the caller falls back to
the heap search, so a map with unusually wide g-bands is still solved exactly.

State slots: ``state[0]`` current bucket, ``state[1]`` entries queued, ``state[2]``
expansions so far. ``g`` starts as zeros; 0 means "not reached" (see search.py).
"""

from numba import njit

from wayplan.kernels.config import CLOSED, EXHAUSTED, FOUND, JIT, RUNNING
from wayplan.kernels.neighbours import move_allowed

OVERFLOW = 3


@njit(**JIT)
def bucket_start(start, queue_cell, queue_g, tails, state):
    queue_cell[0, 0] = start
    queue_g[0, 0] = 0.0
    tails[0] = 1
    state[0] = 0
    state[1] = 1
    state[2] = 0


@njit(**JIT)
def bucket_dijkstra_slice(
    cells,
    cost_per_unit,
    offsets,
    lengths,
    side_a,
    side_b,
    diagonal_rule,
    goal,
    g,
    queue_cell,
    queue_g,
    heads,
    tails,
    state,
    budget,
):
    """``goal < 0`` sweeps the whole component. ``cells`` is the search's own copy."""
    ring, capacity = queue_cell.shape
    mask = capacity - 1  # capacity is a power of two
    current = state[0]
    queued = state[1]
    expanded = state[2]
    moves = offsets.shape[0]
    steps = 0
    status = RUNNING
    while True:
        if queued == 0:
            status = EXHAUSTED
            break
        if steps >= budget:
            break
        if heads[current] == tails[current]:
            current += 1
            if current == ring:
                current = 0
            continue
        slot = heads[current] & mask
        heads[current] += 1
        queued -= 1
        cell = queue_cell[current, slot]
        if cells[cell] == CLOSED or queue_g[current, slot] != g[cell]:
            continue  # expanded already, or superseded by a cheaper entry
        cells[cell] = CLOSED
        expanded += 1
        steps += 1
        if cell == goal:
            status = FOUND
            break
        g_cell = g[cell]
        for k in range(moves):
            nxt = cell + offsets[k]
            c = cells[nxt]
            if c >= CLOSED:
                continue
            if not move_allowed(cells, cell, k, side_a, side_b, diagonal_rule):
                continue
            g_new = g_cell + lengths[k] * (1.0 + c * cost_per_unit)
            g_old = g[nxt]
            if g_old == 0.0 or g_new < g_old:
                bucket = int(g_new) % ring
                if tails[bucket] - heads[bucket] == capacity:
                    status = OVERFLOW
                    break
                g[nxt] = g_new
                slot = tails[bucket] & mask
                tails[bucket] += 1
                queued += 1
                queue_cell[bucket, slot] = nxt
                queue_g[bucket, slot] = g_new
        if status == OVERFLOW:
            break
    state[0] = current
    state[1] = queued
    state[2] = expanded
    return status
