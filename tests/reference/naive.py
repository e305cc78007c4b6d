"""Slow, obvious reference versions of what the planners compute (cf. stumpy's naive.py).

Plain Python on nested loops and ``heapq``: nothing here shares code with the
kernels, so an agreement between the two means something. Grids are given as a
``traversable`` boolean array ``[y, x]`` and a ``cost`` uint8 array ``[y, x]``;
cells are ``(x, y)`` tuples.

The cost model restated from ``wayplan.grid``: stepping into cell ``v`` costs
``length * (1 + cost_scale * c / 252)``, ``length`` 1 orthogonal or sqrt(2)
diagonal, ``c`` the cell's cost, where unknown cells (255, when traversable)
count as free (c = 0).

Diagonal rules, for a diagonal step whose two side cells are the orthogonal
neighbours it passes between (outside the map counts as blocked):

* ``always``: allowed whatever the side cells are;
* ``at_most_one_blocked``: allowed unless both side cells are blocked;
* ``no_corner_cutting``: allowed only if both side cells are traversable (Moving AI).
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections import deque
from collections.abc import Iterator, Sequence

SQRT2 = math.sqrt(2.0)
MAX_TRAVERSABLE = 252
DIAGONAL_RULES = ("always", "at_most_one_blocked", "no_corner_cutting")

ORTHOGONAL = ((1, 0), (0, 1), (-1, 0), (0, -1))
DIAGONAL = ((1, 1), (-1, 1), (-1, -1), (1, -1))

Cell = tuple[int, int]


def is_free(traversable, x: int, y: int) -> bool:
    height, width = len(traversable), len(traversable[0])
    return 0 <= x < width and 0 <= y < height and bool(traversable[y][x])


def step_allowed(traversable, a: Cell, b: Cell, connectivity: int, diagonal: str) -> bool:
    """May the robot step from cell ``a`` to cell ``b``?"""
    dx, dy = b[0] - a[0], b[1] - a[1]
    if not is_free(traversable, *a) or not is_free(traversable, *b):
        return False
    if (dx, dy) in ORTHOGONAL:
        return True
    if (dx, dy) not in DIAGONAL or connectivity != 8:
        return False
    side_1 = is_free(traversable, a[0] + dx, a[1])
    side_2 = is_free(traversable, a[0], a[1] + dy)
    if diagonal == "always":
        return True
    if diagonal == "at_most_one_blocked":
        return side_1 or side_2
    if diagonal == "no_corner_cutting":
        return side_1 and side_2
    raise ValueError(f"unknown diagonal rule {diagonal!r}")


def neighbours(traversable, cell: Cell, connectivity: int, diagonal: str) -> Iterator[Cell]:
    moves = ORTHOGONAL + (DIAGONAL if connectivity == 8 else ())
    for dx, dy in moves:
        other = (cell[0] + dx, cell[1] + dy)
        if step_allowed(traversable, cell, other, connectivity, diagonal):
            yield other


def cell_cost_value(cost, cell: Cell) -> int:
    value = int(cost[cell[1]][cell[0]])
    return 0 if value > MAX_TRAVERSABLE else value


def step_cost(cost, a: Cell, b: Cell, cost_scale: float) -> float:
    """Cost of the step a -> b (already known to be allowed)."""
    length = SQRT2 if a[0] != b[0] and a[1] != b[1] else 1.0
    return length * (1.0 + cost_scale * cell_cost_value(cost, b) / MAX_TRAVERSABLE)


def dijkstra_all(
    traversable,
    cost,
    start: Cell,
    *,
    connectivity: int = 8,
    diagonal: str = "no_corner_cutting",
    cost_scale: float = 1.0,
) -> dict[Cell, float]:
    """Cheapest cost from ``start`` to every reachable cell."""
    best = {start: 0.0}
    done: set[Cell] = set()
    queue = [(0.0, start)]
    while queue:
        g, cell = heapq.heappop(queue)
        if cell in done:
            continue
        done.add(cell)
        for other in neighbours(traversable, cell, connectivity, diagonal):
            candidate = g + step_cost(cost, cell, other, cost_scale)
            if candidate < best.get(other, math.inf):
                best[other] = candidate
                heapq.heappush(queue, (candidate, other))
    return best


def dijkstra(traversable, cost, start: Cell, goal: Cell, **kwargs) -> float | None:
    """Cheapest cost from ``start`` to ``goal``, or None when unreachable."""
    return dijkstra_all(traversable, cost, start, **kwargs).get(goal)


def bfs_hops(
    traversable, source: Cell, *, connectivity: int = 8, diagonal: str = "no_corner_cutting"
) -> dict[Cell, int]:
    """Fewest steps from ``source`` to every reachable cell (ignores lengths and costs)."""
    hops = {source: 0}
    queue = deque([source])
    while queue:
        cell = queue.popleft()
        for other in neighbours(traversable, cell, connectivity, diagonal):
            if other not in hops:
                hops[other] = hops[cell] + 1
                queue.append(other)
    return hops


def reachable(
    traversable,
    start: Cell,
    goal: Cell,
    *,
    connectivity: int = 8,
    diagonal: str = "no_corner_cutting",
) -> bool:
    return goal in bfs_hops(traversable, start, connectivity=connectivity, diagonal=diagonal)


def path_problems(
    cells: Sequence[Sequence[int]],
    traversable,
    start: Cell,
    goal: Cell,
    *,
    connectivity: int = 8,
    diagonal: str = "no_corner_cutting",
) -> list[str]:
    """Everything wrong with a cell path; an empty list means it is legal."""
    problems = []
    path = [(int(c[0]), int(c[1])) for c in cells]
    if not path:
        return ["the path is empty"]
    if path[0] != tuple(start):
        problems.append(f"starts at {path[0]}, not at the start {tuple(start)}")
    if path[-1] != tuple(goal):
        problems.append(f"ends at {path[-1]}, not at the goal {tuple(goal)}")
    for i, cell in enumerate(path):
        if not is_free(traversable, *cell):
            problems.append(f"cell {i} {cell} is blocked or outside the map")
    for i in range(len(path) - 1):
        a, b = path[i], path[i + 1]
        if (
            is_free(traversable, *a)
            and is_free(traversable, *b)
            and not step_allowed(traversable, a, b, connectivity, diagonal)
        ):
            problems.append(f"step {i} {a} -> {b} is not an allowed move ({diagonal})")
    return problems


def path_cost(cells: Sequence[Sequence[int]], cost, cost_scale: float = 1.0) -> float:
    """The cost of a cell path, recomputed step by step from the cost model."""
    path = [(int(c[0]), int(c[1])) for c in cells]
    return math.fsum(step_cost(cost, a, b, cost_scale) for a, b in itertools.pairwise(path))


def graph_dijkstra(
    n: int, edges: Sequence[tuple[int, int, float]], start: int, goal: int, *, directed: bool
) -> float | None:
    """Cheapest cost on an explicit graph given as (from, to, cost) edges."""
    adjacency: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    for a, b, w in edges:
        adjacency[a].append((b, w))
        if not directed:
            adjacency[b].append((a, w))
    best = {start: 0.0}
    done: set[int] = set()
    queue = [(0.0, start)]
    while queue:
        g, node = heapq.heappop(queue)
        if node in done:
            continue
        if node == goal:
            return g
        done.add(node)
        for other, w in adjacency[node]:
            if g + w < best.get(other, math.inf):
                best[other] = g + w
                heapq.heappush(queue, (g + w, other))
    return None
