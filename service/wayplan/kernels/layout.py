"""Building the padded flat cell array the grid kernels read."""

import numpy as np
from numba import njit

from wayplan.kernels.config import BLOCKED, JIT

MAX_TRAVERSABLE = 252


@njit(**JIT)
def _fill(traversable, cost, out):
    h, w = cost.shape
    pw = w + 2
    for y in range(h):
        row = (y + 1) * pw + 1
        for x in range(w):
            c = np.uint32(cost[y, x])
            t = np.uint32(traversable[y, x])
            # Branch-free: random obstacle maps would mispredict every other branch.
            c = c * np.uint32(c <= MAX_TRAVERSABLE)
            out[row + x] = c * t + np.uint32(BLOCKED) * (np.uint32(1) - t)


def padded_cells(traversable: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Flat ``(h+2)*(w+2)`` uint8 array: each traversable cell's entry cost (unknown
    cells, when allowed, count as free) and BLOCKED elsewhere, border included."""
    h, w = cost.shape
    out = np.full((h + 2, w + 2), BLOCKED, dtype=np.uint8)
    _fill(traversable, cost, out.ravel())
    return out.ravel()


@njit(inline="always", **JIT)
def put_cell(out, i, index, padded_width):
    """``out[i] = [x, y]``, the map cell of padded flat ``index``."""
    y = index // padded_width
    out[i, 0] = index - y * padded_width - 1
    out[i, 1] = y - 1


@njit(**JIT)
def unpad_indices(indices, padded_width, reverse):
    """Padded flat indices -> ``(k, 2)`` array of ``[x, y]`` map cells, optionally in
    reverse order (a traced chain runs goal -> start)."""
    n = indices.shape[0]
    out = np.empty((n, 2), dtype=np.int64)
    for i in range(n):
        put_cell(out, i, indices[n - 1 - i] if reverse else indices[i], padded_width)
    return out
