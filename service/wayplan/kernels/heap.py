"""An indexed binary min-heap over cell ids, with decrease-key.

Keys live in ``f`` (indexed by cell); ties prefer the larger ``g``, which on open
maps makes A* run straight at the goal instead of fanning out. ``pos[c]`` is the
heap slot of cell ``c`` or -1; the heap never holds more than one entry a cell,
so it needs no more room than the grid.
"""

from numba import njit

from wayplan.kernels.config import JIT


@njit(inline="always", **JIT)
def _before(f, g, a, b):
    fa, fb = f[a], f[b]
    return fa < fb or (fa == fb and g[a] > g[b])


@njit(**JIT)
def sift_up(heap, pos, f, g, slot):
    cell = heap[slot]
    while slot > 0:
        parent = (slot - 1) >> 1
        other = heap[parent]
        if not _before(f, g, cell, other):
            break
        heap[slot] = other
        pos[other] = slot
        slot = parent
    heap[slot] = cell
    pos[cell] = slot


@njit(**JIT)
def push_or_decrease(heap, pos, f, g, size, cell):
    """Insert ``cell`` or move it up after its key fell; returns the new size."""
    slot = pos[cell]
    if slot < 0:
        heap[size] = cell
        pos[cell] = size
        sift_up(heap, pos, f, g, size)
        return size + 1
    sift_up(heap, pos, f, g, slot)
    return size


@njit(**JIT)
def pop(heap, pos, f, g, size):
    """Remove and return the best cell; the caller's size becomes ``size - 1``."""
    top = heap[0]
    pos[top] = -1
    size -= 1
    if size == 0:
        return top
    cell = heap[size]
    slot = 0
    while True:
        child = 2 * slot + 1
        if child >= size:
            break
        right = child + 1
        if right < size and _before(f, g, heap[right], heap[child]):
            child = right
        if not _before(f, g, heap[child], cell):
            break
        heap[slot] = heap[child]
        pos[heap[slot]] = slot
        slot = child
    heap[slot] = cell
    pos[cell] = slot
    return top
