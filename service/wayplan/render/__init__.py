"""Pictures of maps and plans: layers drawn in order on a canvas, encoded as PNG.

::

    from wayplan.render import render, encode_png, BaseMapLayer, PathLayer

    rgb = render(grid, [BaseMapLayer(), PathLayer(cells, start, goal)])
    png = encode_png(rgb)

``plan_layers(outcome)`` gives the layers of a plan's picture (map, returned field,
the planner's own ``PlannerOutput.layers``, path and markers) and ``plan_png(outcome)``
the PNG, from an :class:`~wayplan.engine.PlanOutcome`: the engine's decoded and
inflated grid and the planner's output, so nothing is decoded twice.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from wayplan.errors import InvalidRequest
from wayplan.grid import Grid
from wayplan.planners.base import GridProblem
from wayplan.render import palette, png
from wayplan.render.canvas import MAX_SIDE, MIN_SIDE, Canvas, PixelGeometry
from wayplan.render.layers import BaseMapLayer, HeatMapLayer, Layer, PathLayer

if TYPE_CHECKING:
    from wayplan.engine import PlanOutcome

__all__ = [
    "MAX_SIDE",
    "MIN_SIDE",
    "BaseMapLayer",
    "Canvas",
    "HeatMapLayer",
    "Layer",
    "PathLayer",
    "PixelGeometry",
    "encode_png",
    "palette",
    "plan_layers",
    "plan_png",
    "render",
]

PNG_MEDIA_TYPE = "image/png"


def render(
    grid: Grid,
    layers: Iterable[Layer],
    *,
    min_side: int = MIN_SIDE,
    max_side: int = MAX_SIDE,
) -> np.ndarray:
    """Draw ``layers`` in order on a canvas of ``grid``; the (height, width, 3) uint8 RGB."""
    canvas = Canvas(
        grid, PixelGeometry.fit(grid.width, grid.height, min_side=min_side, max_side=max_side)
    )
    for layer in layers:
        layer.draw(canvas)
    return canvas.rgb()


def encode_png(rgb: np.ndarray) -> bytes:
    """PNG bytes of a (height, width, 3) uint8 RGB array (see :mod:`wayplan.render.png`)."""
    return png.encode_rgb(np.ascontiguousarray(rgb, dtype=np.uint8))


def plan_layers(outcome: PlanOutcome) -> list[Layer]:
    """The layers of a plan's picture, bottom to top. A plan that failed before its
    start and goal were resolved (START_OUTSIDE_MAP, ...) shows only the map."""
    if not isinstance(outcome.world, Grid):
        raise InvalidRequest(
            "a picture needs a grid map; this plan ran on a graph", {"loc": ["map", "kind"]}
        )
    layers: list[Layer] = [BaseMapLayer()]
    output, problem = outcome.output, outcome.problem
    if output is not None and output.field is not None:
        layers.append(HeatMapLayer.from_field(output.field))
    if output is not None:
        layers.extend(output.layers)
    if isinstance(problem, GridProblem):
        cells = output.cells if output is not None and output.cells is not None else []
        layers.append(PathLayer(np.asarray(cells).reshape(-1, 2), problem.start, problem.goal))
    return layers


def plan_png(outcome: PlanOutcome, *, min_side: int = MIN_SIDE, max_side: int = MAX_SIDE) -> bytes:
    """The PNG of a plan: ``plan_layers`` drawn on the grid the planner searched."""
    layers = plan_layers(outcome)
    return encode_png(render(outcome.grid, layers, min_side=min_side, max_side=max_side))


def warm() -> None:
    """Compile (or load from the numba cache) the raster kernels, with the value types
    the builtin layers give them: grassfire's int32 field, float64 potentials and
    expanded-cell masks, float32 (any other type of field), a Bug layer's blend."""
    grid = Grid(np.zeros((2, 2), dtype=np.uint8))
    canvas = Canvas(grid, PixelGeometry.fit(2, 2, min_side=2, max_side=2))
    BaseMapLayer().draw(canvas)
    for dtype in (np.int32, np.float64, np.float32):
        values = np.arange(4, dtype=dtype)
        HeatMapLayer(values.reshape(2, 2), mask=np.ones((2, 2), dtype=bool)).draw(canvas)
    canvas.blend(np.zeros((2, 2, 3), dtype=np.uint8), 0.5, np.ones((2, 2), dtype=bool))
