"""Building the padded flat cell array in one compiled pass."""

import numpy as np
from numba import njit

from wayplan.kernels.config import BLOCKED, JIT

MAX_TRAVERSABLE = 252


@njit(**JIT)
def pad_cells(traversable, cost, out):
    """``out`` (flat, (h+2)*(w+2)) gets each traversable cell's entry cost (unknown
    cells, when allowed, count as free) and BLOCKED elsewhere, border included."""
    h, w = cost.shape
    pw = w + 2
    out[: pw + 1] = BLOCKED
    for y in range(h):
        row = (y + 1) * pw
        for x in range(w):
            c = cost[y, x]
            if not traversable[y, x]:
                out[row + x + 1] = BLOCKED
            elif c > MAX_TRAVERSABLE:
                out[row + x + 1] = 0
            else:
                out[row + x + 1] = c
        out[row + w + 1] = BLOCKED
        out[row + w + 2] = BLOCKED
    out[(h + 1) * pw :] = BLOCKED


def padded_cells(traversable: np.ndarray, cost: np.ndarray) -> np.ndarray:
    h, w = cost.shape
    out = np.empty((h + 2) * (w + 2), dtype=np.uint8)
    pad_cells(traversable, cost, out)
    return out
