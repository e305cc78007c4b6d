"""Neighbour tables on a padded flat grid (one blocked cell of border all round),
so kernels need no bounds checks: index = (y + 1) * padded_width + (x + 1)."""

import math

import numpy as np
from numba import njit

from wayplan.kernels.config import (
    DIAGONAL_ALWAYS,
    DIAGONAL_AT_MOST_ONE_BLOCKED,
    JIT,
)

# Orthogonal moves first, then diagonals; the order fixes tie-breaking.
_DX = np.array([1, 0, -1, 0, 1, -1, -1, 1], dtype=np.int64)
_DY = np.array([0, 1, 0, -1, 1, 1, -1, -1], dtype=np.int64)


def neighbour_table(padded_width: int, connectivity: int):
    """Offsets, step lengths and the two side offsets of each diagonal move."""
    n = 4 if connectivity == 4 else 8
    dx, dy = _DX[:n], _DY[:n]
    offsets = dy * padded_width + dx
    lengths = np.where((dx != 0) & (dy != 0), math.sqrt(2.0), 1.0)
    side_a = dx.copy()  # horizontal side cell
    side_b = dy * padded_width  # vertical side cell
    return offsets.astype(np.int64), lengths.astype(np.float64), side_a, side_b.astype(np.int64)


@njit(inline="always", **JIT)
def move_allowed(passable, cell, k, side_a, side_b, diagonal_rule):
    """May a move in direction ``k`` from ``cell`` be taken (target already free)?"""
    if k < 4 or diagonal_rule == DIAGONAL_ALWAYS:
        return True
    a = passable[cell + side_a[k]]
    b = passable[cell + side_b[k]]
    if diagonal_rule == DIAGONAL_AT_MOST_ONE_BLOCKED:
        return a or b
    return a and b
