"""Grid kernels called directly: padding, neighbour tables, move rules, the heap search
through compaction (a deliberately tiny heap), resumable slices, the bucket queue's
overflow signal and the wavefront. Buffers are allocated here, as a wrapper would."""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference import naive

from wayplan.kernels import config as kc
from wayplan.kernels.buckets import (
    OVERFLOW,
    bucket_buffers,
    bucket_dijkstra_slice,
    bucket_ring,
    bucket_start,
)
from wayplan.kernels.heap import compact
from wayplan.kernels.layout import padded_cells
from wayplan.kernels.neighbours import move_allowed, neighbour_table
from wayplan.kernels.search import (
    grid_search_slice,
    search_buffers,
    search_start,
    trace_came,
)
from wayplan.kernels.wavefront import wavefront_slice

GUARD = -12345.0


class Padded:
    """A map as the kernels see it: flat padded cells and the neighbour table."""

    def __init__(
        self,
        cost: np.ndarray,
        connectivity: int = 8,
        diagonal: int = kc.DIAGONAL_NO_CORNER_CUTTING,
        cost_scale: float = 1.0,
        traversable: np.ndarray | None = None,
    ) -> None:
        self.cost = cost
        self.traversable = cost <= 252 if traversable is None else traversable
        self.height, self.width = cost.shape
        self.pw = self.width + 2
        self.cells = padded_cells(self.traversable, cost)
        (self.offsets, self.dx, self.dy, self.lengths, self.side_a, self.side_b) = neighbour_table(
            self.pw, connectivity
        )
        self.diagonal = diagonal
        self.cost_per_unit = cost_scale / 252.0
        self.cost_scale = cost_scale
        self.connectivity = connectivity

    def index(self, x: int, y: int) -> int:
        return (y + 1) * self.pw + x + 1

    def cell(self, index: int) -> tuple[int, int]:
        return index % self.pw - 1, index // self.pw - 1

    @property
    def rule(self) -> str:
        return {
            kc.DIAGONAL_ALWAYS: "always",
            kc.DIAGONAL_AT_MOST_ONE_BLOCKED: "at_most_one_blocked",
            kc.DIAGONAL_NO_CORNER_CUTTING: "no_corner_cutting",
        }[self.diagonal]


def heap_sweep(
    p: Padded,
    start: tuple[int, int],
    capacity: int,
    budget: int = 10**9,
    goal: int = -1,
    sizes: list[tuple[int, int]] | None = None,
    compactions: list[int] | None = None,
):
    """A full Dijkstra sweep (goal -1) with a heap of ``capacity`` slots, carved out of
    a larger buffer whose tail is a guard band that must stay untouched."""
    work = p.cells.copy()
    came = np.empty(work.size, dtype=np.uint8)
    g, _, _, state = search_buffers(work.size, 1, g_unset=0.0)
    keys = np.full(capacity + 4096, GUARD)
    ids = np.full(capacity + 4096, -7, dtype=np.int64)
    hk, hid = keys[:capacity], ids[:capacity]
    search_start(p.index(*start), 0.0, g, hk, hid, state)
    compactions = [] if compactions is None else compactions
    while True:
        status = grid_search_slice(
            work,
            p.cost_per_unit,
            p.pw,
            p.offsets,
            p.dx,
            p.dy,
            p.lengths,
            p.side_a,
            p.side_b,
            p.diagonal,
            goal,
            0.0,
            kc.H_ZERO,
            g,
            came,
            hk,
            hid,
            state,
            budget,
        )
        if sizes is not None:  # (heap entries, open cells) after each slice
            sizes.append((int(state[0]), int(((g > 0) & (work != kc.CLOSED)).sum())))
        if status == kc.HEAP_FULL:  # the caller's part: compact, then go on
            state[0] = compact(hk, hid, int(state[0]), work)
            compactions.append(int(state[0]))
        elif status != kc.RUNNING:
            break
    assert np.all(keys[capacity:] == GUARD) and np.all(ids[capacity:] == -7), "heap overrun"
    return status, g, int(state[1]), came


def random_cost(seed: int, width: int, height: int, density: float = 0.2) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cost = rng.integers(0, 253, size=(height, width)).astype(np.uint8)
    cost[rng.random((height, width)) < density] = 254
    cost[0, 0] = 0
    return cost


def g_by_cell(p: Padded, g: np.ndarray) -> dict[tuple[int, int], float]:
    grid = g.reshape(p.height + 2, p.pw)[1:-1, 1:-1]
    return {
        (x, y): float(grid[y, x]) for y in range(p.height) for x in range(p.width) if grid[y, x] > 0
    }


# --------------------------------------------------------------- layout


def test_padded_cells() -> None:
    cost = np.array([[0, 10, 254], [253, 255, 252]], dtype=np.uint8)
    traversable = np.array([[True, True, False], [False, True, True]])
    flat = padded_cells(traversable, cost).reshape(4, 5)
    blocked = kc.BLOCKED
    assert flat[0].tolist() == [blocked] * 5 and flat[-1].tolist() == [blocked] * 5
    assert flat[:, 0].tolist() == [blocked] * 4 and flat[:, -1].tolist() == [blocked] * 4
    # Traversable cells keep their cost; unknown (255) when traversable counts as free.
    assert flat[1:-1, 1:-1].tolist() == [[0, 10, blocked], [blocked, 0, 252]]


@pytest.mark.parametrize("connectivity", [4, 8])
def test_neighbour_table(connectivity: int) -> None:
    pw = 9
    offsets, dx, dy, lengths, side_a, side_b = neighbour_table(pw, connectivity)
    assert len(offsets) == connectivity
    assert offsets.tolist() == (dy * pw + dx).tolist()
    moves = set(zip(dx.tolist(), dy.tolist(), strict=True))
    expected = {(1, 0), (-1, 0), (0, 1), (0, -1)}
    if connectivity == 8:
        expected |= {(1, 1), (1, -1), (-1, 1), (-1, -1)}
    assert moves == expected
    assert list(dx[:4] * dy[:4]) == [0] * 4  # orthogonal moves come first
    for k in range(connectivity):
        diagonal = dx[k] != 0 and dy[k] != 0
        assert lengths[k] == (math.sqrt(2) if diagonal else 1.0)
        if diagonal:  # the two side cells: one step in x, one step in y
            assert side_a[k] == dx[k] and side_b[k] == dy[k] * pw


@pytest.mark.parametrize(
    ("rule", "name"),
    [
        (kc.DIAGONAL_ALWAYS, "always"),
        (kc.DIAGONAL_AT_MOST_ONE_BLOCKED, "at_most_one_blocked"),
        (kc.DIAGONAL_NO_CORNER_CUTTING, "no_corner_cutting"),
    ],
)
def test_move_allowed_matches_the_reference(rule: int, name: str) -> None:
    """Every diagonal move from the centre of every 3x3 pattern of blocked cells."""
    for pattern in range(1 << 9):
        free = np.array([(pattern >> i) & 1 for i in range(9)], dtype=bool).reshape(3, 3)
        free[1, 1] = True
        p = Padded(np.where(free, 0, 254).astype(np.uint8), diagonal=rule)
        centre = p.index(1, 1)
        for k in range(8):
            target = (1 + int(p.dx[k]), 1 + int(p.dy[k]))
            if not free[target[1], target[0]]:
                continue
            expected = naive.step_allowed(free, (1, 1), target, 8, name)
            assert move_allowed(p.cells, centre, k, p.side_a, p.side_b, rule) == expected


# --------------------------------------------------------------- heap search


def test_a_tiny_heap_compacts_instead_of_overrunning() -> None:
    """Random costs push cells many times, so stale entries pile up. A heap just big
    enough for the open cells plus one expansion's pushes (what compaction guarantees)
    but smaller than the entries a roomy heap holds at its peak must compact, and the
    result must still equal the reference."""
    cost = random_cost(1, 40, 40, density=0.1)
    p = Padded(cost, cost_scale=20.0)
    sizes: list[tuple[int, int]] = []
    status, g_roomy, expanded, _ = heap_sweep(
        p, (0, 0), capacity=p.cells.size + 8, budget=1, sizes=sizes
    )
    capacity = max(open_cells for _, open_cells in sizes) + len(p.offsets)
    peak = max(entries for entries, _ in sizes)
    assert peak + len(p.offsets) > capacity, "the case would not need compaction"
    compactions: list[int] = []
    status, g_tiny, expanded_tiny, _ = heap_sweep(
        p, (0, 0), capacity=capacity, compactions=compactions
    )
    assert status == kc.EXHAUSTED
    assert compactions and max(compactions) + len(p.offsets) <= capacity
    assert expanded_tiny == expanded
    reference = naive.dijkstra_all(p.traversable, cost, (0, 0), cost_scale=20.0)
    assert g_by_cell(p, g_tiny) == pytest.approx(
        {c: v for c, v in reference.items() if c != (0, 0)}, rel=1e-12
    )
    assert np.array_equal(g_tiny, g_roomy)


@pytest.mark.parametrize("budget", [1, 2, 7, 1000])
def test_heap_search_slices_resume_exactly(budget: int) -> None:
    p = Padded(random_cost(2, 25, 20))
    _, g_once, expanded_once, _ = heap_sweep(p, (0, 0), capacity=p.cells.size + 8)
    _, g_sliced, expanded_sliced, _ = heap_sweep(
        p, (0, 0), capacity=p.cells.size + 8, budget=budget
    )
    assert expanded_sliced == expanded_once
    assert np.array_equal(g_sliced, g_once)


@pytest.mark.parametrize(
    "diagonal", [kc.DIAGONAL_ALWAYS, kc.DIAGONAL_AT_MOST_ONE_BLOCKED, kc.DIAGONAL_NO_CORNER_CUTTING]
)
def test_trace_reproduces_the_cost(diagonal: int) -> None:
    cost = random_cost(3, 20, 20)
    p = Padded(cost, diagonal=diagonal, cost_scale=3.0)
    reference = naive.dijkstra_all(p.traversable, cost, (0, 0), diagonal=p.rule, cost_scale=3.0)
    goal = max(reference, key=reference.get)  # the farthest reachable cell
    status, g, _, came = heap_sweep(p, (0, 0), capacity=p.cells.size + 8, goal=p.index(*goal))
    assert status == kc.FOUND
    check_trace(p, cost, came, goal, reference[goal])
    assert g[p.index(*goal)] == pytest.approx(reference[goal], rel=1e-12)


def check_trace(p: Padded, cost: np.ndarray, came, goal: tuple[int, int], optimum: float) -> None:
    """The path ``trace_came`` walks back is legal under the rule and costs the optimum."""
    chain = trace_came(came, p.offsets, p.index(0, 0), p.index(*goal))
    path = [p.cell(int(i)) for i in chain[::-1]]
    assert path[0] == (0, 0) and path[-1] == goal
    assert not naive.path_problems(path, p.traversable, (0, 0), goal, diagonal=p.rule)
    assert naive.path_cost(path, cost, p.cost_scale) == pytest.approx(optimum, rel=1e-12)


# --------------------------------------------------------------- bucket queue


def bucket_sweep(p: Padded, start: tuple[int, int], capacity: int, budget: int = 10**9):
    ring = bucket_ring(p.cost_scale)
    assert ring is not None
    work = p.cells.copy()
    g = np.zeros(work.size)
    came = np.empty(work.size, dtype=np.uint8)
    h, w = p.traversable.shape
    queue_cell, heads, tails, state = bucket_buffers(ring, h, w, capacity)
    bucket_start(p.index(*start), queue_cell, tails, state)
    while True:
        status = bucket_dijkstra_slice(
            work,
            p.cost_per_unit,
            p.offsets,
            p.lengths,
            p.side_a,
            p.side_b,
            p.diagonal,
            -1,
            g,
            came,
            queue_cell,
            heads,
            tails,
            state,
            budget,
        )
        if status != kc.RUNNING:
            return status, g, int(state[2]), tails - heads, came


@pytest.mark.parametrize("budget", [1, 5, 10**9])
def test_bucket_queue_matches_the_reference(budget: int) -> None:
    cost = random_cost(4, 30, 25)
    p = Padded(cost, cost_scale=2.0)
    status, g, _, _, came = bucket_sweep(p, (0, 0), capacity=1 << 12, budget=budget)
    assert status == kc.EXHAUSTED
    reference = naive.dijkstra_all(p.traversable, cost, (0, 0), cost_scale=2.0)
    assert g_by_cell(p, g) == pytest.approx(
        {c: v for c, v in reference.items() if c != (0, 0)}, rel=1e-12
    )
    for goal in sorted(reference, key=reference.get)[-5:]:  # the farthest cells
        check_trace(p, cost, came, goal, reference[goal])


def test_bucket_queue_reports_overflow_instead_of_overwriting() -> None:
    """A queue of 4 slots cannot hold an open map's wavefront: the kernel must say so
    (the planner then falls back to the heap) and never hold more than fits."""
    p = Padded(np.zeros((20, 20), dtype=np.uint8))
    status, _, _, lengths, _ = bucket_sweep(p, (10, 10), capacity=4)
    assert status == OVERFLOW
    assert np.all(lengths <= 4) and np.all(lengths >= 0)


# --------------------------------------------------------------- wavefront


@pytest.mark.parametrize("connectivity", [4, 8])
@pytest.mark.parametrize("budget", [1, 3, 10**9])
def test_wavefront_is_bfs_and_resumes(connectivity: int, budget: int) -> None:
    cost = random_cost(5, 23, 17, density=0.3)
    p = Padded(cost, connectivity=connectivity)
    dist = np.full(p.cells.size, -1, dtype=np.int32)
    queue = np.empty(p.cells.size, dtype=np.int64)
    dist[p.index(0, 0)] = 0
    queue[0] = p.index(0, 0)
    state = np.array([0, 1], dtype=np.int64)
    while (
        status := wavefront_slice(
            p.cells, p.offsets, p.side_a, p.side_b, p.diagonal, -1, dist, queue, state, budget
        )
    ) == kc.RUNNING:
        pass
    assert status == kc.FOUND
    hops = naive.bfs_hops(p.traversable, (0, 0), connectivity=connectivity)
    field = dist.reshape(p.height + 2, p.pw)[1:-1, 1:-1]
    for y in range(p.height):
        for x in range(p.width):
            assert field[y, x] == hops.get((x, y), -1)
    assert state[0] == state[1] == len(hops)  # every reached cell dequeued once
