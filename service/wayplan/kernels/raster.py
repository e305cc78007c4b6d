"""Compiled raster passes of the renderer (:mod:`wayplan.render`): per-cell arrays
through a colour table onto the picture's RGB pixels, in one pass over the pixels.

Pixel ``(r, c)`` shows cell ``(rows[r], cols[c])`` (the picture's
:class:`~wayplan.render.canvas.PixelGeometry`: flipped rows, scaled up or sampled down),
so no per-pixel copy of a per-cell array is ever made. ``out`` is the picture,
(height, width, 3) uint8, written in place.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wayplan.kernels.config import JIT_NO_NRT


@njit(inline="always", **JIT_NO_NRT)
def _over(under: int, over: int, weight: int) -> int:
    """``over`` at opacity ``weight``/255 on ``under``, rounded as Pillow's composite
    rounds (its DIV255), so a blend is the same byte whichever does it."""
    mixed = under * (255 - weight) + over * weight + 128
    return ((mixed >> 8) + mixed) >> 8


@njit(**JIT_NO_NRT)
def paint_table(cells, table, rows, cols, out):
    """``out[r, c] = table[cells[rows[r], cols[c]]]``: one-byte cell values (costs)
    through a (256, 3) colour table."""
    for r in range(rows.size):
        row = cells[rows[r]]
        for c in range(cols.size):
            colour = table[row[cols[c]]]
            out[r, c, 0] = colour[0]
            out[r, c, 1] = colour[1]
            out[r, c, 2] = colour[2]


@njit(**JIT_NO_NRT)
def shown_range(values, mask):
    """(low, high, count) of the float32 values where ``mask`` is true and the value is
    finite: the range a heat map scales over (count 0: nothing to show)."""
    low, high = np.float32(np.inf), np.float32(-np.inf)
    count = 0
    height, width = values.shape
    for y in range(height):
        for x in range(width):
            value = np.float32(values[y, x])
            if mask[y, x] and np.isfinite(value):
                low = min(low, value)
                high = max(high, value)
                count += 1
    return low, high, count


@njit(**JIT_NO_NRT)
def blend_heat(values, mask, low, scale, table, weight, rows, cols, out):
    """Blend a heat map over ``out``: each pixel whose cell is in ``mask`` with a finite
    value gets ``table[level]`` at opacity ``weight``/255, where ``level`` is
    ``(value - low) * scale`` in float32, clipped to 0..255 and truncated (``scale``
    0: level 255, a field of one value). Other pixels stay as they are."""
    for r in range(rows.size):
        y = rows[r]
        for c in range(cols.size):
            x = cols[c]
            value = np.float32(values[y, x])
            if not (mask[y, x] and np.isfinite(value)):
                continue
            if scale > 0:
                level = (value - low) * scale
                level = min(max(level, np.float32(0.0)), np.float32(255.0))
            else:
                level = np.float32(255.0)
            colour = table[np.uint8(level)]
            for k in range(3):
                out[r, c, k] = _over(out[r, c, k], colour[k], weight)


@njit(**JIT_NO_NRT)
def blend_cells(rgb, mask, weight, rows, cols, out):
    """Blend per-cell colours ``rgb`` (grid_height, grid_width, 3) over ``out`` at
    opacity ``weight``/255 where ``mask`` is true; other pixels stay as they are."""
    for r in range(rows.size):
        y = rows[r]
        for c in range(cols.size):
            x = cols[c]
            if mask[y, x]:
                for k in range(3):
                    out[r, c, k] = _over(out[r, c, k], rgb[y, x, k], weight)
