"""Dijkstra on a padded grid with a bucket queue instead of a heap.

Every grid step costs at least 1 (length >= 1, cost factor >= 1), so with buckets
one unit of g wide, a cell taken from the lowest non-empty bucket can never be
improved by another cell of that bucket: each bucket's cells are final and can be
expanded in any order. First-in first-out within a bucket keeps the wavefront's
memory access as local as a BFS; every queue operation is O(1).

The buckets are a ring of ``ring`` fixed-size circular queues (ring a power of two
above the largest step cost, so the ring never wraps onto the bucket being expanded).
An improved cell is queued again; its older entry sits in the same or a later bucket
than the new one, so it is popped after the cell is closed and skipped: no g needs to
be stored with an entry. If a queue would overflow the kernel returns OVERFLOW and
the caller falls back to the heap search, so a map with unusually wide g-bands is
still solved exactly.

State slots: ``state[0]`` current bucket, ``state[1]`` entries queued, ``state[2]``
expansions so far. ``g`` starts as zeros; 0 means "not reached" (see search.py).
"""

import math

import numpy as np
from numba import njit

from wayplan.kernels.config import CLOSED, EXHAUSTED, FOUND, JIT_NO_NRT, RUNNING
from wayplan.kernels.neighbours import move_allowed

OVERFLOW = 3
# Bucket queues above this many buckets (large cost_scale) would cost more memory than
# they save time; the heap search handles those.
MAX_BUCKETS = 64


def bucket_ring(cost_scale: float) -> int | None:
    """Buckets needed for steps of length <= sqrt 2 and cost factor <= 1 + cost_scale
    (a power of two, for a cheap wrap-around), or None when that is above MAX_BUCKETS."""
    needed = int(math.sqrt(2.0) * (1.0 + cost_scale)) + 2
    ring = 1 << (needed - 1).bit_length()
    return ring if ring <= MAX_BUCKETS else None


def bucket_buffers(ring: int, height: int, width: int, capacity: int | None = None):
    """``(queue_cell, heads, tails, state)`` for a ``height`` x ``width`` grid.

    A bucket holds about one band of the wavefront; 8x the perimeter leaves room for
    re-queued cells (a power of two for cheap wrap-around)."""
    if capacity is None:
        capacity = 1 << max(12, int(8 * (width + height)).bit_length())
    queue_cell = np.empty((ring, capacity), dtype=np.int64)
    heads = np.zeros(ring, dtype=np.int64)
    tails = np.zeros(ring, dtype=np.int64)
    state = np.zeros(3, dtype=np.int64)
    return queue_cell, heads, tails, state


@njit(**JIT_NO_NRT)
def bucket_start(start, queue_cell, tails, state):
    queue_cell[0, 0] = start
    tails[0] = 1
    state[0] = 0
    state[1] = 1
    state[2] = 0


@njit(**JIT_NO_NRT)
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
    came,
    queue_cell,
    heads,
    tails,
    state,
    budget,
):
    """``goal < 0`` sweeps the whole component. ``cells`` is the search's own copy;
    ``came`` gets each reached cell's incoming move, as in ``grid_search_slice``."""
    ring, capacity = queue_cell.shape
    mask = capacity - 1
    ring_mask = ring - 1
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
        head = heads[current]
        if head == tails[current]:
            current = (current + 1) & ring_mask
            continue
        heads[current] = head + 1
        queued -= 1
        cell = queue_cell[current, head & mask]
        if cells[cell] == CLOSED:
            continue  # an older entry of a cell expanded already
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
                bucket = int(g_new) & ring_mask
                tail = tails[bucket]
                if tail - heads[bucket] == capacity:
                    status = OVERFLOW
                    break
                g[nxt] = g_new
                came[nxt] = k
                tails[bucket] = tail + 1
                queued += 1
                queue_cell[bucket, tail & mask] = nxt
        if status == OVERFLOW:
            break
    state[0] = current
    state[1] = queued
    state[2] = expanded
    return status
