"""Adapters for the peer libraries, each set up to solve the same problem as one of our
planners (or as close as the library allows; the differences are stated).

Every adapter splits its work in two: ``build`` (turning our map into the
library's input: a weight array, a graph, a CSR matrix; done once per map and
reported separately) and the timed ``run`` (the search and the path). Imports
are lazy so a missing library only removes its rows.

Semantics, from each library's source (versions in the report header):

* pyastar2d ``astar_path(weights, start, goal, allow_diagonal=True)``: a step into a
  cell costs that cell's weight whatever its direction, so a diagonal costs 1, not
  sqrt 2; diagonals are always allowed (corner cutting). Our ``diagonal=always``
  with diagonals costing 1 is a BFS: its cost equals our grassfire hop count.
* tcod ``Pathfinder`` on ``SimpleGraph(cost, cardinal, diagonal)``: a step costs
  ``edge cost * cost[target]``, diagonals always allowed (= our ``always``); integer
  costs, so sqrt 2 is approximated (1000/1414, or the classic 2/3).
  ``CustomGraph``: the four cardinal edges, and each diagonal edge as its own rule
  whose ``condition`` array (checked at the node the edge leaves) is 1 only where
  both side cells are free: our ``no_corner_cutting``.
* python-pathfinding ``AStarFinder(diagonal_movement=only_when_no_obstacle)``: octile
  heuristic, sqrt 2 diagonals, no corner cutting. Pure Python.
* networkx ``astar_path`` / ``dijkstra_path`` on an 8-connected grid graph we build
  (sqrt 2 diagonals, no corner cutting). Pure Python.
* scipy ``csgraph.dijkstra`` on the same graph as a CSR matrix: single source, no
  early exit, so it is compared with our Dijkstra full sweep.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from bench.planners import SQRT2, Case, Outcome

# Directions (dx, dy): orthogonal, then diagonal.
DIRECTIONS = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1))


def versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for dist in ("pyastar2d", "tcod", "pathfinding", "networkx", "scipy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _built(build: Callable[[], Case]) -> Case:
    """Run ``build`` (untimed set-up) and record how long it took."""
    t0 = time.perf_counter()
    case = build()
    case.build_s = time.perf_counter() - t0
    return case


# -- pyastar2d -----------------------------------------------------------------------


def pyastar2d_call(free: np.ndarray, start, goal) -> Case:
    import pyastar2d

    def build() -> Case:
        weights = np.where(free, np.float32(1.0), np.float32(np.inf)).astype(np.float32)
        s = (start[1], start[0])  # (i, j) = (y, x)
        g = (goal[1], goal[0])

        def run():
            return pyastar2d.astar_path(weights, s, g, allow_diagonal=True)

        def finish(path) -> Outcome:
            if path is None:
                return Outcome()
            return Outcome(cost=float(len(path) - 1), cells=path[:, ::-1])

        return Case(run, finish)

    return _built(build)


# -- tcod ----------------------------------------------------------------------------


def _tcod_case(graph, start, goal, unit: int, keep) -> Case:
    """A fresh Pathfinder per call (it caches its search), rooted at the start, asked
    for the path to the goal: the A* call."""
    import tcod.path

    def run():
        pf = tcod.path.Pathfinder(graph)
        pf.add_root((start[1], start[0]))
        return pf, pf.path_to((goal[1], goal[0]))

    def finish(raw) -> Outcome:
        pf, path = raw
        dist = int(pf.distance[goal[1], goal[0]])
        if dist == np.iinfo(pf.distance.dtype).max:
            return Outcome()
        return Outcome(cost=dist / unit, cells=np.asarray(path)[:, ::-1])

    case = Case(run, finish)
    case.keep = keep  # type: ignore[attr-defined]  # arrays the C side points into
    return case


def tcod_simple_call(free: np.ndarray, start, goal, cardinal: int, diagonal: int) -> Case:
    import tcod.path

    def build() -> Case:
        cost = free.astype(np.int8)  # 1 free, 0 blocked
        graph = tcod.path.SimpleGraph(cost=cost, cardinal=cardinal, diagonal=diagonal)
        return _tcod_case(graph, start, goal, cardinal, (cost,))

    return _built(build)


def side_free(free: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """Where a diagonal step (dx, dy) from a cell has both orthogonal side cells free
    (cells off the map count as blocked)."""
    h, w = free.shape
    fp = np.zeros((h + 2, w + 2), dtype=bool)
    fp[1:-1, 1:-1] = free
    same_row = fp[1 : h + 1, 1 + dx : 1 + dx + w]
    same_col = fp[1 + dy : 1 + dy + h, 1 : w + 1]
    return same_row & same_col


def tcod_custom_ncc_call(
    free: np.ndarray, start, goal, cardinal: int = 1000, diagonal: int = 1414
) -> Case:
    import tcod.path

    def build() -> Case:
        cost = free.astype(np.int8)
        graph = tcod.path.CustomGraph(free.shape)
        graph.add_edges(
            edge_map=[[0, cardinal, 0], [cardinal, 0, cardinal], [0, cardinal, 0]], cost=cost
        )
        conditions = []
        for dx, dy in DIRECTIONS[4:]:
            condition = side_free(free, dx, dy).astype(np.int8)
            conditions.append(condition)
            graph.add_edge((dy, dx), diagonal, cost=cost, condition=condition)
        graph.set_heuristic(cardinal=cardinal, diagonal=diagonal)
        return _tcod_case(graph, start, goal, cardinal, (cost, conditions))

    return _built(build)


# -- python-pathfinding --------------------------------------------------------------


def pathfinding_call(free: np.ndarray, start, goal) -> Case:
    from pathfinding.core.diagonal_movement import DiagonalMovement
    from pathfinding.core.grid import Grid
    from pathfinding.finder.a_star import AStarFinder

    def build() -> Case:
        grid = Grid(matrix=free.astype(np.int64).tolist())  # >0 walkable, weight 1

        def run():
            # find_path cleans the grid left by the previous call (part of its cost).
            finder = AStarFinder(diagonal_movement=DiagonalMovement.only_when_no_obstacle)
            end = grid.node(*goal)
            path, runs = finder.find_path(grid.node(*start), end, grid)
            return path, runs, end.g

        def finish(raw) -> Outcome:
            path, runs, g = raw
            if not path:
                return Outcome(expanded=runs)
            cells = np.array([(n.x, n.y) if hasattr(n, "x") else n for n in path])
            return Outcome(cost=float(g), expanded=int(runs), cells=cells)

        return Case(run, finish)

    return _built(build)


# -- graphs for networkx and scipy ---------------------------------------------------


def grid_edges(free: np.ndarray, *, directions=DIRECTIONS):
    """Directed edges of the 8-connected, no-corner-cutting grid graph: (source index,
    target index, length) arrays, grouped by source in row-major order (CSR order)."""
    h, w = free.shape
    n = h * w
    idx = np.arange(n, dtype=np.int64).reshape(h, w)
    fp = np.zeros((h + 2, w + 2), dtype=bool)
    fp[1:-1, 1:-1] = free
    targets = np.empty((n, len(directions)), dtype=np.int64)
    valid = np.empty((n, len(directions)), dtype=bool)
    lengths = np.empty(len(directions))
    for k, (dx, dy) in enumerate(directions):
        ok = free & fp[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
        if dx and dy:
            ok &= side_free(free, dx, dy)
        valid[:, k] = ok.ravel()
        targets[:, k] = (idx + dy * w + dx).ravel()
        lengths[k] = SQRT2 if dx and dy else 1.0
    src = np.broadcast_to(np.arange(n, dtype=np.int64)[:, None], valid.shape)[valid]
    return src, targets[valid], np.broadcast_to(lengths, valid.shape)[valid]


def scipy_call(free: np.ndarray, start, goal) -> Case:
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    h, w = free.shape

    def build() -> Case:
        src, dst, lengths = grid_edges(free)
        indptr = np.zeros(h * w + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=h * w), out=indptr[1:])
        index_type = np.int32 if dst.size < 2**31 else np.int64
        matrix = csr_matrix(
            (lengths.astype(np.float64), dst.astype(index_type), indptr.astype(index_type)),
            shape=(h * w, h * w),
        )
        source = goal[1] * w + goal[0]

        def run():
            return dijkstra(matrix, directed=True, indices=source)

        def finish(dist) -> Outcome:
            f = dist.reshape(h, w)
            return Outcome(
                cost=float(f[start[1], start[0]]), expanded=int(np.isfinite(dist).sum()), field=f
            )

        return Case(run, finish)

    return _built(build)


def _octile(w: int):
    f = SQRT2 - 1.0

    def h(u: int, v: int) -> float:
        uy, ux = divmod(u, w)
        vy, vx = divmod(v, w)
        dx, dy = abs(ux - vx), abs(uy - vy)
        return f * dx + dy if dx < dy else f * dy + dx

    return h


def networkx_graph(free: np.ndarray):
    import networkx as nx

    src, dst, lengths = grid_edges(free, directions=DIRECTIONS[:2] + DIRECTIONS[4:6])
    graph = nx.Graph()
    graph.add_nodes_from(np.flatnonzero(free.ravel()).tolist())
    graph.add_weighted_edges_from(zip(src.tolist(), dst.tolist(), lengths.tolist(), strict=True))
    return graph


def networkx_calls(free: np.ndarray, start, goal) -> tuple[Case, Case]:
    """A* (octile heuristic) and Dijkstra, point to point, on one graph built once."""
    import networkx as nx

    w = free.shape[1]
    t0 = time.perf_counter()
    graph = networkx_graph(free)
    build_s = time.perf_counter() - t0
    s = start[1] * w + start[0]
    t = goal[1] * w + goal[0]

    def finish(path: list[int]) -> Outcome:
        cells = np.array([(v % w, v // w) for v in path])
        return Outcome(cost=float(nx.path_weight(graph, path, "weight")), cells=cells)

    def astar():
        return nx.astar_path(graph, s, t, heuristic=_octile(w), weight="weight")

    def dijkstra():
        return nx.dijkstra_path(graph, s, t, weight="weight")

    return Case(astar, finish, build_s), Case(dijkstra, finish, build_s)


def isclose(a: float | None, b: float | None, rel: float = 1e-9) -> bool:
    return a is not None and b is not None and math.isclose(a, b, rel_tol=rel, abs_tol=1e-9)
