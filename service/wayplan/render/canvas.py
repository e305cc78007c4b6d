"""The canvas layers draw on: an RGB image of a grid, and the cell ↔ pixel mapping.

The image shows the map as a map-frame plot: x to the right and y up, so grid row 0
(y-min) is the BOTTOM row of pixels. Small maps are scaled up by a whole number of
pixels per cell (nearest neighbour, so every cell is a crisp square) until the longer
side reaches ``min_side`` (without passing ``max_side``); maps longer than
``max_side`` are sampled down.

Layers draw in two ways, and may mix them: raster (``paint``, ``paint_table``,
``blend``, ``blend_heat``: per-cell numpy arrays in the grid's own row order, mapped to
pixels by the picture's geometry; all but ``paint`` in one compiled pass over the
pixels, :mod:`wayplan.kernels.raster`) and vector (``draw``, a Pillow ``ImageDraw`` in
pixel coordinates, with ``cells_to_pixels`` and ``world_to_pixels`` to place things).
The canvas keeps a numpy array and a Pillow
image and copies between them only when a layer switches from one way to the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw

from wayplan.grid import Grid
from wayplan.kernels import raster

MIN_SIDE = 512
MAX_SIDE = 2048


@dataclass(frozen=True, slots=True)
class PixelGeometry:
    """Where each pixel samples the grid: ``rows[r]`` is the grid row under image row
    ``r`` (image row 0 at the top), ``cols[c]`` the grid column under image column ``c``."""

    grid_width: int
    grid_height: int
    rows: np.ndarray
    cols: np.ndarray

    @classmethod
    def fit(
        cls,
        grid_width: int,
        grid_height: int,
        *,
        min_side: int = MIN_SIDE,
        max_side: int = MAX_SIDE,
    ) -> PixelGeometry:
        if not 1 <= min_side <= max_side:
            raise ValueError("need 1 <= min_side <= max_side")
        longest = max(grid_width, grid_height)
        if longest > max_side:
            step = -(-longest // max_side)  # ceil: the image fits within max_side
            width, height = -(-grid_width // step), -(-grid_height // step)
        else:
            # At least min_side long, in whole pixels per cell, and never over max_side.
            scale = max(1, min(-(-min_side // longest), max_side // longest))
            width, height = grid_width * scale, grid_height * scale
        cols = (np.arange(width, dtype=np.int64) * grid_width) // width
        rows = grid_height - 1 - (np.arange(height, dtype=np.int64) * grid_height) // height
        return cls(grid_width, grid_height, rows, cols)

    @property
    def width(self) -> int:
        return int(self.cols.size)

    @property
    def height(self) -> int:
        return int(self.rows.size)

    @property
    def pixels_per_cell(self) -> float:
        return self.width / self.grid_width

    def to_image(self, cells: np.ndarray) -> np.ndarray:
        """A per-cell array (grid_height, grid_width, ...) as a per-pixel one
        (height, width, ...), flipped so that grid row 0 is at the bottom."""
        # One cell a pixel (most large maps): a flipped view, no copy.
        rows = cells[::-1] if self.height == self.grid_height else cells.take(self.rows, axis=0)
        return rows if self.width == self.grid_width else rows.take(self.cols, axis=1)

    def cells_to_pixels(self, cells: np.ndarray) -> np.ndarray:
        """Continuous cell coordinates (N x 2 [x, y]; cell (i, j) spans [i, i+1) x
        [j, j+1)) as N x 2 float pixel coordinates [column, row] (row 0 at the top)."""
        cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        px = cells[:, 0] * (self.width / self.grid_width)
        py = (self.grid_height - cells[:, 1]) * (self.height / self.grid_height)
        return np.column_stack([px, py])


class Canvas:
    """One picture being drawn. ``grid`` is the map it shows (after inflation, when a
    plan's picture); layers read it but never change it."""

    def __init__(self, grid: Grid, geometry: PixelGeometry) -> None:
        self.grid = grid
        self.geometry = geometry
        self._array: np.ndarray | None = np.full(
            (geometry.height, geometry.width, 3), 255, dtype=np.uint8
        )
        self._image: Image.Image | None = None

    # ---------------------------------------------------------------- raster

    @property
    def pixels(self) -> np.ndarray:
        """The (height, width, 3) uint8 RGB array, writable, image orientation."""
        if self._array is None:
            self._array = np.array(self._image, dtype=np.uint8)
            self._image = None
        return self._array

    def fill_pixels(self, rgb_pixels: np.ndarray) -> None:
        """Replace the whole picture with a (height, width, 3) uint8 array."""
        if rgb_pixels.shape != (self.geometry.height, self.geometry.width, 3):
            raise ValueError(f"expected a {self.geometry.height}x{self.geometry.width} RGB array")
        self._array = np.ascontiguousarray(rgb_pixels, dtype=np.uint8)
        self._image = None

    def paint(self, mask_cells: np.ndarray, rgb: tuple[int, int, int]) -> None:
        """Colour the pixels of every cell where ``mask_cells`` (grid order) is true."""
        self.pixels[self.geometry.to_image(mask_cells)] = rgb

    def _per_cell(self, array: np.ndarray, what: str, *tail: int) -> None:
        """The compiled passes index without bounds checks: every per-cell array must
        have the grid's shape (and a table 256 rows of RGB)."""
        expected = (self.geometry.grid_height, self.geometry.grid_width, *tail)
        if array.shape != expected:
            raise ValueError(f"{what} of shape {array.shape}, expected {expected}")

    def paint_table(self, cells: np.ndarray, table: np.ndarray) -> None:
        """Colour every pixel by its cell's one-byte value (grid order) through a
        (256, 3) uint8 table, replacing the picture."""
        cells = np.ascontiguousarray(cells, dtype=np.uint8)
        table = _colour_table(table)
        self._per_cell(cells, "cell values")
        geometry = self.geometry
        raster.paint_table(
            cells,
            table,
            geometry.rows,
            geometry.cols,
            self.pixels,
        )

    def blend(self, rgb_cells: np.ndarray, alpha: float, mask_cells: np.ndarray) -> None:
        """Alpha-composite a per-cell RGB array (grid order) over the picture, with
        opacity ``alpha`` in [0, 1] where ``mask_cells`` is true; other cells stay."""
        rgb_cells = np.ascontiguousarray(rgb_cells, dtype=np.uint8)
        mask_cells = np.ascontiguousarray(mask_cells, dtype=np.bool_)
        self._per_cell(rgb_cells, "colours", 3)
        self._per_cell(mask_cells, "mask")
        geometry = self.geometry
        raster.blend_cells(
            rgb_cells,
            mask_cells,
            _weight(alpha),
            geometry.rows,
            geometry.cols,
            self.pixels,
        )

    def blend_heat(
        self, values: np.ndarray, mask_cells: np.ndarray, table: np.ndarray, alpha: float
    ) -> None:
        """Blend per-cell ``values`` (grid order) as colours of ``table`` (256, 3) over
        the picture with opacity ``alpha``, where ``mask_cells`` is true and the value
        finite; values are scaled from their minimum (``table[0]``) to their maximum
        (``table[255]``) over those cells, one value everywhere being ``table[255]``."""
        values = np.ascontiguousarray(values)
        mask_cells = np.ascontiguousarray(mask_cells, dtype=np.bool_)
        table = _colour_table(table)
        self._per_cell(values, "values")
        self._per_cell(mask_cells, "mask")
        low, high, count = raster.shown_range(values, mask_cells)
        if count == 0:
            return
        # float32, as the kernel computes the level (numba hands back a Python float).
        low, high = np.float32(low), np.float32(high)
        scale = np.float32(255.0 / (float(high) - float(low))) if high > low else np.float32(0)
        geometry = self.geometry
        raster.blend_heat(
            values,
            mask_cells,
            low,
            scale,
            table,
            _weight(alpha),
            geometry.rows,
            geometry.cols,
            self.pixels,
        )

    # ---------------------------------------------------------------- vector

    @property
    def draw(self) -> ImageDraw.ImageDraw:
        """A Pillow drawing context on the picture, in pixel coordinates."""
        if self._image is None:
            self._image = Image.fromarray(self._array)
            self._array = None
        return ImageDraw.Draw(self._image)

    @property
    def pixels_per_cell(self) -> float:
        return self.geometry.pixels_per_cell

    def cells_to_pixels(self, cells: np.ndarray, *, centres: bool = True) -> np.ndarray:
        """Integer cells (N x 2 [x, y]) as pixel coordinates of their centres (or of
        their lower-left corners with ``centres=False``)."""
        cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        return self.geometry.cells_to_pixels(cells + 0.5 if centres else cells)

    def world_to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Map-frame points (N x 2 metres) as pixel coordinates."""
        return self.geometry.cells_to_pixels(self.grid.world_to_cells_float(xy))

    # ---------------------------------------------------------------- output

    def image(self) -> Image.Image:
        if self._image is None:
            return Image.fromarray(self._array)
        return self._image

    def rgb(self) -> np.ndarray:
        return self.pixels


def _weight(alpha: float) -> int:
    """Opacity ``alpha`` (clamped to [0, 1]) in 255ths, as a blend kernel takes it."""
    return round(min(1.0, max(0.0, alpha)) * 255.0)


def _colour_table(table: np.ndarray) -> np.ndarray:
    table = np.ascontiguousarray(table, dtype=np.uint8)
    if table.shape != (256, 3):
        raise ValueError(f"colour table of shape {table.shape}, expected (256, 3)")
    return table
