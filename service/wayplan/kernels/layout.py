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
