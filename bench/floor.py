"""The floor: a plain compiled BFS sweep, the least work a whole-map wavefront can do.

Same padded layout as the service's kernels (one flat ``uint8`` array, a one-cell
blocked border so no bounds checks, row-major flat offsets), built here with
numpy so the floor shares no code with the planners it is compared against.
One call, no slicing, no termination checks, no path. ``bfs_floor`` ignores
corners (any free diagonal neighbour is entered); ``bfs_floor_ncc`` also needs
both side cells free, the ``no_corner_cutting`` rule, for a like-for-like
comparison with grassfire under that rule.
"""

from __future__ import annotations

import numpy as np
from numba import njit

BLOCKED = 255

# Orthogonal moves first, then diagonals.
_DX = np.array([1, 0, -1, 0, 1, -1, -1, 1], dtype=np.int64)
_DY = np.array([0, 1, 0, -1, 1, 1, -1, -1], dtype=np.int64)


def padded_layout(free: np.ndarray) -> np.ndarray:
    """Flat (h+2)*(w+2) uint8: 0 for free cells, BLOCKED for the rest and the border."""
    h, w = free.shape
    out = np.full((h + 2, w + 2), BLOCKED, dtype=np.uint8)
    out[1:-1, 1:-1] = np.where(free, 0, BLOCKED)
    return out.ravel()


def offsets(padded_width: int) -> np.ndarray:
    return _DY * padded_width + _DX


@njit(cache=True, nogil=True)
def bfs_floor(cells, offsets, source, dist, queue):
    """Hop counts from ``source``; ``dist`` must be -1 everywhere. Returns cells reached."""
    dist[source] = 0
    queue[0] = source
    head = 0
    tail = 1
    while head < tail:
        cell = queue[head]
        head += 1
        d = dist[cell] + 1
        for k in range(8):
            nxt = cell + offsets[k]
            if cells[nxt] != BLOCKED and dist[nxt] < 0:
                dist[nxt] = d
                queue[tail] = nxt
                tail += 1
    return tail


@njit(cache=True, nogil=True)
def bfs_floor_ncc(cells, offsets, side_a, side_b, source, dist, queue):
    """As ``bfs_floor``, but a diagonal step needs both orthogonal side cells free."""
    dist[source] = 0
    queue[0] = source
    head = 0
    tail = 1
    while head < tail:
        cell = queue[head]
        head += 1
        d = dist[cell] + 1
        for k in range(8):
            nxt = cell + offsets[k]
            if cells[nxt] == BLOCKED or dist[nxt] >= 0:
                continue
            if k >= 4 and (
                cells[cell + side_a[k]] == BLOCKED or cells[cell + side_b[k]] == BLOCKED
            ):
                continue
            dist[nxt] = d
            queue[tail] = nxt
            tail += 1
    return tail


class Floor:
    """A map's padded layout, built once; ``sweep`` is the timed call (allocation of
    the distance and queue arrays included, as in grassfire)."""

    def __init__(self, free: np.ndarray, source_xy: tuple[int, int], *, no_corner_cutting: bool):
        self.width = free.shape[1] + 2
        self.cells = padded_layout(free)
        self.offsets = offsets(self.width)
        self.side_a = _DX.copy()
        self.side_b = _DY * self.width
        self.source = (source_xy[1] + 1) * self.width + source_xy[0] + 1
        self.no_corner_cutting = no_corner_cutting

    def sweep(self) -> tuple[np.ndarray, int]:
        """(hop counts, flat padded, -1 unreached; number of cells reached)."""
        dist = np.full(self.cells.size, -1, dtype=np.int32)
        queue = np.empty(self.cells.size, dtype=np.int64)
        if self.no_corner_cutting:
            n = bfs_floor_ncc(
                self.cells, self.offsets, self.side_a, self.side_b, self.source, dist, queue
            )
        else:
            n = bfs_floor(self.cells, self.offsets, self.source, dist, queue)
        return dist, int(n)

    def unpad(self, values: np.ndarray) -> np.ndarray:
        return values.reshape(-1, self.width)[1:-1, 1:-1]
