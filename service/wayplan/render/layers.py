"""Layers: each draws one thing on a :class:`~wayplan.render.canvas.Canvas`.

A layer is any object with ``draw(canvas)`` (the :class:`Layer` protocol); the
renderer draws a list of them in order, so a planner adds its own (potential-field
contours, Bug hit and leave points, a driven trajectory, footprints) by returning them
in ``PlannerOutput.layers``, without any change here. This module imports no Pillow:
a planner can build layers without loading the drawing code.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from wayplan.render import palette

if TYPE_CHECKING:
    from wayplan.render.canvas import Canvas

RGB = tuple[int, int, int]
ROUND_JOINTS_MAX = 4096  # polyline vertices


@runtime_checkable
class Layer(Protocol):
    def draw(self, canvas: Canvas) -> None: ...


@dataclass(frozen=True, slots=True)
class BaseMapLayer:
    """The canvas grid's cells by cost: free, cost shading, inscribed (inflation),
    lethal and unknown in the colours of :mod:`wayplan.render.palette`."""

    def draw(self, canvas: Canvas) -> None:
        canvas.paint_table(canvas.grid.cost, palette.COST_TABLE)


@dataclass(frozen=True, slots=True)
class HeatMapLayer:
    """Per-cell values (grid_height x grid_width, grid row order) as a colour ramp,
    blended over the map. Cells that are not finite, or outside ``mask``, stay as they
    are; values are scaled from their minimum to their maximum over the shown cells."""

    values: np.ndarray
    mask: np.ndarray | None = None
    alpha: float = 0.6

    @classmethod
    def from_field(cls, field: np.ndarray, *, alpha: float = 0.6) -> HeatMapLayer:
        """A planner's field where negative means unreached (grassfire's -1)."""
        field = np.asarray(field)
        return cls(field, mask=field >= 0, alpha=alpha)

    @classmethod
    def from_cells(cls, mask: np.ndarray, *, alpha: float = 0.45) -> HeatMapLayer:
        """A set of cells (such as the expanded ones) in one colour of the ramp."""
        mask = np.asarray(mask, dtype=bool)
        return cls(np.ones(mask.shape), mask=mask, alpha=alpha)

    def draw(self, canvas: Canvas) -> None:
        # One compiled pass for the range, one over the pixels from value and mask
        # through the palette into the picture (wayplan.kernels.raster): no per-cell
        # levels, colours or masks in between.
        values = np.asarray(self.values)
        if values.dtype not in _HEAT_DTYPES:
            values = values.astype(np.float32)
        mask = np.ones(values.shape, dtype=bool) if self.mask is None else self.mask
        canvas.blend_heat(values, np.asarray(mask, dtype=bool), palette.HEAT_TABLE, self.alpha)


# Value types the heat kernels take as they are (others are converted to float32 first).
_HEAT_DTYPES = (np.dtype(np.float32), np.dtype(np.float64), np.dtype(np.int32))


@dataclass(frozen=True, slots=True)
class PathLayer:
    """A cell path as a polyline through cell centres, with the start and goal marked.
    ``cells`` may be empty (a failed plan still shows where it was asked to go)."""

    cells: np.ndarray  # (k, 2) [x, y]
    start: tuple[int, int] | None = None
    goal: tuple[int, int] | None = None
    colour: RGB = palette.PATH_RGB

    def line_width(self, canvas: Canvas) -> int:
        # Under a third of a cell, so on a scaled-up map the line stays inside the cells
        # it passes; never under 2 pixels, so it shows on a large map.
        return max(2, int(canvas.pixels_per_cell * 0.3))

    def marker_radius(self, canvas: Canvas) -> float:
        return max(4.0, canvas.pixels_per_cell * 0.45)

    def draw(self, canvas: Canvas) -> None:
        cells = _corners(np.asarray(self.cells, dtype=np.float64).reshape(-1, 2))
        draw = canvas.draw
        if len(cells) >= 2:
            # A flat list of floats: no tuple per point for the garbage collector to
            # walk (it would, often, with a large result alive beside the picture).
            points = canvas.cells_to_pixels(cells).ravel().tolist()
            # Round joints close the notches of a thick line at each turn; on a long
            # winding path they cost more than the line, and at 2 pixels none show.
            width = self.line_width(canvas)
            joint = "curve" if width > 2 and len(cells) <= ROUND_JOINTS_MAX else None
            draw.line(points, fill=self.colour, width=width, joint=joint)
        radius = self.marker_radius(canvas)
        for cell, colour in ((self.start, palette.START_RGB), (self.goal, palette.GOAL_RGB)):
            if cell is not None:
                ((x, y),) = canvas.cells_to_pixels(np.array([cell])).tolist()
                draw.ellipse(
                    (x - radius, y - radius, x + radius, y + radius),
                    fill=colour,
                    outline=(255, 255, 255),
                )


def _corners(cells: np.ndarray) -> np.ndarray:
    """The path's end points and the points where it turns: the same line, drawn with
    a fraction of the segments (a grid path is mostly straight runs)."""
    if len(cells) <= 2:
        return cells
    steps = np.diff(cells, axis=0)
    keep = np.ones(len(cells), dtype=bool)
    keep[1:-1] = np.any(steps[1:] != steps[:-1], axis=1)
    return cells[keep]
