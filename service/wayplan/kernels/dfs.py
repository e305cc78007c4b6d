"""Depth-first search with an explicit stack: finds a path, not a short one.

State slots: ``state[0]`` stack size, ``state[1]`` expansions so far.
"""

from numba import njit

from wayplan.kernels.config import BLOCKED, EXHAUSTED, FOUND, JIT_NO_NRT, RUNNING
from wayplan.kernels.neighbours import move_allowed


@njit(**JIT_NO_NRT)
def dfs_slice(
    cells, offsets, side_a, side_b, diagonal_rule, goal, visited, parent, stack, state, budget
):
    size = state[0]
    expanded = state[1]
    moves = offsets.shape[0]
    steps = 0
    status = RUNNING
    while True:
        if size == 0:
            status = EXHAUSTED
            break
        if steps >= budget:
            break
        size -= 1
        cell = stack[size]
        expanded += 1
        steps += 1
        if cell == goal:
            status = FOUND
            break
        # Push in reverse so the first move in the table is explored first.
        for j in range(moves):
            k = moves - 1 - j
            nxt = cell + offsets[k]
            if cells[nxt] == BLOCKED or visited[nxt] != 0:
                continue
            if not move_allowed(cells, cell, k, side_a, side_b, diagonal_rule):
                continue
            visited[nxt] = 1
            parent[nxt] = cell
            stack[size] = nxt
            size += 1
    state[0] = size
    state[1] = expanded
    return status
