"""Neighbour tables on a padded flat grid (one blocked cell of border all round),
so kernels need no bounds checks: index = (y + 1) * padded_width + (x + 1)."""

import math

import numpy as np
from numba import njit

from wayplan.kernels.config import BLOCKED, DIAGONAL_ALWAYS, DIAGONAL_AT_MOST_ONE_BLOCKED, JIT

# Orthogonal moves first, then diagonals; the order fixes tie-breaking.
_DX = np.array([1, 0, -1, 0, 1, -1, -1, 1], dtype=np.int64)
_DY = np.array([0, 1, 0, -1, 1, 1, -1, -1], dtype=np.int64)


def neighbour_table(padded_width: int, connectivity: int):
    """Per move: flat offset, dx, dy, step length, and the flat offsets of the two
    side cells a diagonal passes between."""
    n = 4 if connectivity == 4 else 8
    dx, dy = _DX[:n].copy(), _DY[:n].copy()
    offsets = dy * padded_width + dx
    lengths = np.where((dx != 0) & (dy != 0), math.sqrt(2.0), 1.0)
    return offsets, dx, dy, lengths, dx.copy(), dy * padded_width


@njit(inline="always", **JIT)
def move_allowed(cells, cell, k, side_a, side_b, diagonal_rule):
    """May a move in direction ``k`` from ``cell`` be taken (target already free)?"""
    if k < 4 or diagonal_rule == DIAGONAL_ALWAYS:
        return True
    a = cells[cell + side_a[k]] != BLOCKED
    b = cells[cell + side_b[k]] != BLOCKED
    if diagonal_rule == DIAGONAL_AT_MOST_ONE_BLOCKED:
        return a or b
    return a and b
