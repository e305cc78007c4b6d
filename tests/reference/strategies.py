"""Hypothesis strategies shared by the planner tests: random grid problems.

A case is a small grid with lethal, inscribed and unknown cells and, half the time,
random traversal costs 0..252 with a random ``cost_scale``; unknown cells are
traversable in half the cases. Start and goal are traversable (the engine checks
that before a planner runs) and may coincide. The grid comes from a numpy seed the
strategy draws, so a failing example prints as a seed plus a picture of the grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from wayplan.grid import INSCRIBED, LETHAL, UNKNOWN, Grid


@dataclass(frozen=True)
class Case:
    grid: Grid
    traversable: np.ndarray
    start: tuple[int, int]
    goal: tuple[int, int]
    cost_scale: float
    seed: int

    def __repr__(self) -> str:  # what hypothesis prints for a failing example
        rows = "\n".join(
            "".join(_char(v, t) for v, t in zip(row, trow, strict=True))
            for row, trow in zip(self.grid.cost, self.traversable, strict=True)
        )
        return (
            f"Case(seed={self.seed}, {self.grid.width}x{self.grid.height}, "
            f"start={self.start}, goal={self.goal}, cost_scale={self.cost_scale})\n{rows}"
        )

    def _repr_pretty_(self, printer, cycle: bool) -> None:  # hypothesis' pretty printer
        printer.text(repr(self))


def _char(value: int, traversable: bool) -> str:
    if not traversable:
        return "@"
    return "." if value in (0, UNKNOWN) else "c"


@st.composite
def grid_cases(draw, max_side: int = 24) -> Case:
    seed = draw(st.integers(0, 2**32 - 1))
    width = draw(st.integers(1, max_side))
    height = draw(st.integers(1, max_side))
    density = draw(st.sampled_from([0.0, 0.15, 0.3, 0.45]))
    with_costs = draw(st.booleans())
    # Up to 20 Dijkstra uses its bucket queue; 50 and 200 need more buckets than it keeps,
    # so it falls back to the heap search.
    cost_scale = (
        draw(st.sampled_from([0.0, 0.5, 1.0, 3.0, 20.0, 50.0, 200.0])) if with_costs else 1.0
    )
    allow_unknown = draw(st.booleans())
    rng = np.random.default_rng(seed)
    if with_costs:
        cost = rng.integers(0, 253, size=(height, width))
    else:
        cost = np.zeros((height, width), dtype=np.int64)
    roll = rng.random((height, width))
    cost[roll < density] = LETHAL
    cost[(roll >= density) & (roll < density + 0.05)] = INSCRIBED
    cost[(roll >= density + 0.05) & (roll < density + 0.12)] = UNKNOWN
    start = (int(rng.integers(width)), int(rng.integers(height)))
    goal = (int(rng.integers(width)), int(rng.integers(height)))
    for x, y in (start, goal):  # endpoints are traversable, as the engine guarantees
        if cost[y, x] > 252:
            cost[y, x] = 0
    grid = Grid(cost.astype(np.uint8))
    return Case(grid, grid.traversable(allow_unknown=allow_unknown), start, goal, cost_scale, seed)
