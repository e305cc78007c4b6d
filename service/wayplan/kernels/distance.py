"""Exact squared Euclidean distance to the nearest marked cell, in two separable passes.

Felzenszwalb and Huttenlocher's method ("Distance Transforms of Sampled Functions",
2012): a pass down each column gives the vertical distance to the nearest mark, then
the lower envelope of parabolas along each row gives the exact squared distance. The
row pass runs over a band of rows per call, so its wrapper can stop between bands.
"""

import numpy as np
from numba import njit

from wayplan.kernels.config import JIT_NO_NRT, RUNNING


@njit(**JIT_NO_NRT)
def column_distances(marked, far, out):
    """``out[y, x]``: rows from (y, x) to the nearest marked cell in column x, or ``far``."""
    height, width = marked.shape
    for x in range(width):
        out[0, x] = 0 if marked[0, x] else far
    for y in range(1, height):
        for x in range(width):
            if marked[y, x]:
                out[y, x] = 0
            else:
                above = out[y - 1, x]
                out[y, x] = far if above >= far else above + 1
    for y in range(height - 2, -1, -1):
        for x in range(width):
            below = out[y + 1, x] + 1
            if below < out[y, x]:
                out[y, x] = below
    return RUNNING


@njit(**JIT_NO_NRT)
def inflate_rows(columns, cost, radius_sq, lethal, inscribed, out, row_start, row_stop, v, z):
    """For rows ``row_start..row_stop``: ``out`` is ``inscribed`` where a non-lethal
    cell's squared distance to a lethal centre is ``<= radius_sq``, else ``cost``.
    ``v`` (int64) and ``z`` (float64, one longer) are the envelope's buffers."""
    width = cost.shape[1]
    for y in range(row_start, row_stop):
        # Lower envelope of the parabolas (x - q)^2 + columns[y, q]^2.
        k = 0
        v[0] = 0
        z[0] = -np.inf
        z[1] = np.inf
        for q in range(1, width):
            fq = float(columns[y, q]) ** 2 + q * q
            while True:  # z[0] = -inf ends this at k = 0 at the latest
                p = v[k]
                s = (fq - (float(columns[y, p]) ** 2 + p * p)) / (2.0 * (q - p))
                if s > z[k]:
                    break
                k -= 1
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = np.inf
        k = 0
        for x in range(width):
            while z[k + 1] < x:
                k += 1
            p = v[k]
            d = float(columns[y, p])
            dist_sq = (x - p) * (x - p) + d * d
            c = cost[y, x]
            out[y, x] = inscribed if (c != lethal and dist_sq <= radius_sq) else c
    return RUNNING
