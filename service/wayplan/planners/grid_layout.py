"""Turning a GridProblem into the padded flat arrays the kernels read, and back."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

import numpy as np
from pydantic import Field

from wayplan.errors import NoValidPath
from wayplan.grid import MAX_TRAVERSABLE
from wayplan.kernels import config as kc
from wayplan.kernels.layout import padded_cells, unpad_indices
from wayplan.kernels.neighbours import neighbour_table
from wayplan.planners.base import GridProblem, Termination
from wayplan.planners.registry import PlannerOptions


class DiagonalRule(StrEnum):
    always = "always"
    at_most_one_blocked = "at_most_one_blocked"
    no_corner_cutting = "no_corner_cutting"


DIAGONAL_CODES = {
    DiagonalRule.always: kc.DIAGONAL_ALWAYS,
    DiagonalRule.at_most_one_blocked: kc.DIAGONAL_AT_MOST_ONE_BLOCKED,
    DiagonalRule.no_corner_cutting: kc.DIAGONAL_NO_CORNER_CUTTING,
}


class GridMoveOptions(PlannerOptions):
    """How a robot may step between cells."""

    connectivity: Literal[4, 8] = Field(8, description="4: orthogonal steps only; 8: diagonals")
    diagonal: DiagonalRule = Field(
        DiagonalRule.no_corner_cutting,
        description="when a diagonal step is allowed; no_corner_cutting is the Moving AI rule "
        "and keeps the robot off obstacle corners",
    )


@dataclass(frozen=True, slots=True)
class PaddedGrid:
    """The kernels' view of a problem: one flat uint8 array of entry costs with BLOCKED
    for every cell the robot may not enter and for a one-cell border."""

    width: int  # padded width = map width + 2
    cells: np.ndarray  # uint8 flat, 0..252 entry cost or BLOCKED
    cost_per_unit: float  # cost_scale / 252
    offsets: np.ndarray
    move_dx: np.ndarray
    move_dy: np.ndarray
    lengths: np.ndarray
    side_a: np.ndarray
    side_b: np.ndarray
    diagonal_rule: int
    start: int
    goal: int

    @classmethod
    def build(cls, problem: GridProblem, moves: GridMoveOptions) -> PaddedGrid:
        w = problem.traversable.shape[1]
        offsets, move_dx, move_dy, lengths, side_a, side_b = neighbour_table(
            w + 2, moves.connectivity
        )
        return cls(
            w + 2,
            padded_cells(problem.traversable, problem.grid.cost),
            problem.cost_scale / MAX_TRAVERSABLE,
            offsets,
            move_dx,
            move_dy,
            lengths,
            side_a,
            side_b,
            DIAGONAL_CODES[moves.diagonal],
            cls._index(w + 2, problem.start),
            cls._index(w + 2, problem.goal),
        )

    @property
    def size(self) -> int:
        return int(self.cells.size)

    @staticmethod
    def _index(padded_width: int, cell: tuple[int, int]) -> int:
        return (cell[1] + 1) * padded_width + (cell[0] + 1)

    def to_cells(self, indices: np.ndarray, *, reverse: bool = False) -> np.ndarray:
        """Padded flat indices -> (k, 2) array of [x, y] map cells (``reverse``: last first)."""
        return unpad_indices(np.asarray(indices, dtype=np.int64), self.width, reverse)

    def unpad_field(self, values: np.ndarray) -> np.ndarray:
        return values.reshape(-1, self.width)[1:-1, 1:-1]


def run_sliced(
    step: Callable[[int], int], expanded: Callable[[], int], termination: Termination, what: str
) -> None:
    """Call a resumable kernel slice until it finishes, checking the stop rule between
    slices. Raises NoValidPath when the kernel ran out of cells to expand."""
    while True:
        status = step(termination.next_slice(expanded()))
        if status == kc.FOUND:
            return
        if status == kc.EXHAUSTED:
            raise NoValidPath(
                f"{what}: the goal is not reachable from the start", expanded=expanded()
            )
