"""A 4-ary min-heap of (key, id) entries with lazy deletion.

Four children a node halve the depth of a binary heap, and the four keys sit in
one cache line; measured on a 1000 x 1000 A* run it is ~1.5x faster than binary.

Keys are stored in the heap itself, so sifting touches contiguous memory rather
than per-node arrays. A node whose cost improves is pushed again; the older entry
has the larger key, so it surfaces after the node is closed and is skipped then.

Capacity is fixed up front; when it fills, ``compact`` drops the entries of
closed nodes and duplicates, which leaves at most one entry per open node, so
capacity = number of nodes + one expansion's pushes always suffices.
"""

import numpy as np
from numba import njit

from wayplan.kernels.config import CLOSED, JIT


@njit(inline="always", **JIT)
def sift_up(hk, hid, slot, key, node):
    """Put (key, node) into the hole at ``slot``, moving larger parents down."""
    while slot > 0:
        parent = (slot - 1) >> 2
        if hk[parent] <= key:
            break
        hk[slot] = hk[parent]
        hid[slot] = hid[parent]
        slot = parent
    hk[slot] = key
    hid[slot] = node


@njit(inline="always", **JIT)
def push(hk, hid, size, key, node):
    sift_up(hk, hid, size, key, node)
    return size + 1


@njit(inline="always", **JIT)
def smallest_child(hk, first, size):
    """(slot, key) of the smallest of the children from ``first`` (< ``size``)."""
    if first + 3 < size:
        # All four children: pick the smallest with selects, not branches (which
        # child wins is a coin toss the predictor cannot learn).
        k0 = hk[first]
        k1 = hk[first + 1]
        k2 = hk[first + 2]
        k3 = hk[first + 3]
        a = first if k0 <= k1 else first + 1
        ka = min(k0, k1)
        b = first + 2 if k2 <= k3 else first + 3
        kb = min(k2, k3)
        return (a if ka <= kb else b), min(ka, kb)
    best = first
    best_key = hk[first]
    for child in range(first + 1, size):
        if hk[child] < best_key:
            best_key = hk[child]
            best = child
    return best, best_key


@njit(inline="always", **JIT)
def sift_down(hk, hid, slot, size):
    key = hk[slot]
    node = hid[slot]
    while True:
        first = 4 * slot + 1
        if first >= size:
            break
        best, best_key = smallest_child(hk, first, size)
        if best_key >= key:
            break
        hk[slot] = best_key
        hid[slot] = hid[best]
        slot = best
    hk[slot] = key
    hid[slot] = node


@njit(inline="always", **JIT)
def _fill_root(hk, hid, size, key, node):
    """The root's entry has been taken: put (key, node) among the first ``size``.

    Floyd's order: the hole walks down to a leaf along the smallest children, without
    comparing each level against the entry that will fill it; that entry (for a pop
    the last one, usually among the largest) then moves up from there, usually not at
    all. The per-level "stop here?" branch of a plain sift-down is the one a predictor
    gets wrong; on a 1000 x 1000 A* run this is ~1.6x faster."""
    slot = 0
    while True:
        first = 4 * slot + 1
        if first >= size:
            break
        best, best_key = smallest_child(hk, first, size)
        hk[slot] = best_key
        hid[slot] = hid[best]
        slot = best
    sift_up(hk, hid, slot, key, node)


@njit(inline="always", **JIT)
def pop(hk, hid, size):
    """Remove the best entry; returns (node, new size)."""
    node = hid[0]
    size -= 1
    if size > 0:
        _fill_root(hk, hid, size, hk[size], hid[size])
    return node, size


@njit(inline="always", **JIT)
def replace_top(hk, hid, size, key, node):
    """Pop the best entry and push (key, node) (not better than it) in one pass;
    returns the popped node. ``size`` is unchanged."""
    top = hid[0]
    _fill_root(hk, hid, size, key, node)
    return top


@njit(**JIT)
def compact(hk, hid, size, cells):
    """Keep the best entry of each node not yet CLOSED in ``cells`` and re-heapify.
    Rare (only when the heap is full), so its scratch array is allocated here."""
    seen = np.zeros(cells.shape[0], dtype=np.int64)
    kept = 0
    for i in range(size):
        node = hid[i]
        if cells[node] == CLOSED:
            continue
        j = seen[node] - 1
        if j < 0:
            hk[kept] = hk[i]
            hid[kept] = node
            kept += 1
            seen[node] = kept
        elif hk[i] < hk[j]:
            hk[j] = hk[i]
    for slot in range((kept - 2) // 4, -1, -1):
        sift_down(hk, hid, slot, kept)
    return kept
