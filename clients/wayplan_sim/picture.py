"""Pictures of a drive: the map, the planned path and the driven trajectory as a PNG
(``wayplan.render`` layers), and the drive as an animated GIF.

Both show the window of the map that holds its known cells, the plan and the drive (a
ROS map is often mostly unknown space round the mapped area). An animation has at most
``MAX_FRAMES`` frames, evenly spaced in time, and a picture at most ``GIF_MAX_SIDE``
pixels on a side (large maps are sampled down): the file stays small whatever the
drive's length or the map's size. The map and the planned path are drawn once; each
frame adds the trajectory so far on a copy.
"""

from __future__ import annotations

import math

import numpy as np

from wayplan.grid import UNKNOWN, Grid, Origin
from wayplan.render import BaseMapLayer, Canvas, Layer, PathLayer, PixelGeometry, encode_png
from wayplan.render.potential import PolylineLayer
from wayplan.render.trajectory import TrajectoryLayer

MAX_FRAMES = 100
GIF_MIN_SIDE = 256
GIF_MAX_SIDE = 480
GIF_FRAME_MS = 80
GIF_LAST_FRAME_MS = 1500  # the end stays on screen a moment before the loop restarts
MARGIN_CELLS = 10


def shown_part(grid: Grid, points: np.ndarray) -> Grid:
    """The window of ``grid`` that holds its known cells and ``points`` (N x 2 metres),
    with a margin: the same map frame, a smaller picture."""
    rows, cols = np.nonzero(grid.cost != UNKNOWN)
    cells = grid.world_to_cells_float(points).astype(np.int64)
    xs = np.concatenate([cols, cells[:, 0]])
    ys = np.concatenate([rows, cells[:, 1]])
    if xs.size == 0:
        return grid
    x0 = max(int(xs.min()) - MARGIN_CELLS, 0)
    y0 = max(int(ys.min()) - MARGIN_CELLS, 0)
    x1 = min(int(xs.max()) + MARGIN_CELLS + 1, grid.width)
    y1 = min(int(ys.max()) + MARGIN_CELLS + 1, grid.height)
    if x0 >= x1 or y0 >= y1 or (x0, y0, x1, y1) == (0, 0, grid.width, grid.height):
        return grid
    o, res = grid.origin, grid.resolution
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    corner = Origin(o.x + res * (c * x0 - s * y0), o.y + res * (s * x0 + c * y0), o.yaw)
    return Grid(grid.cost[y0:y1, x0:x1], res, corner)


def _window(grid: Grid, poses: np.ndarray, planned: np.ndarray | None, start, goal) -> Grid:
    points = [np.asarray(poses, dtype=np.float64).reshape(-1, 3)[:, :2],
              np.array([start[:2], goal[:2]], dtype=np.float64)]  # fmt: skip
    if planned is not None:
        points.append(np.asarray(planned, dtype=np.float64).reshape(-1, 3)[:, :2])
    return shown_part(grid, np.vstack(points))


def _markers(grid: Grid, start: tuple[float, ...], goal: tuple[float, ...]) -> PathLayer:
    cells = [grid.world_to_cell(p[0], p[1]) for p in (start, goal)]
    return PathLayer(np.zeros((0, 2)), tuple(cells[0]), tuple(cells[1]))


def _background(
    grid: Grid, planned: np.ndarray | None, start: tuple[float, ...], goal: tuple[float, ...]
) -> list[Layer]:
    layers: list[Layer] = [BaseMapLayer()]
    if planned is not None and len(planned) >= 2:
        layers.append(PolylineLayer(np.asarray(planned)[:, :2]))
    layers.append(_markers(grid, start, goal))
    return layers


def _canvas(grid: Grid, geometry: PixelGeometry, layers: list[Layer]) -> Canvas:
    canvas = Canvas(grid, geometry)
    for layer in layers:
        layer.draw(canvas)
    return canvas


def drive_png(
    grid: Grid,
    poses: np.ndarray,
    *,
    planned: np.ndarray | None,
    start: tuple[float, ...],
    goal: tuple[float, ...],
    radius: float,
) -> bytes:
    """The PNG of a whole drive."""
    grid = _window(grid, poses, planned, start, goal)
    layers = _background(grid, planned, start, goal)
    layers.append(TrajectoryLayer(np.asarray(poses), radius))
    canvas = _canvas(grid, PixelGeometry.fit(grid.width, grid.height), layers)
    return encode_png(canvas.rgb())


def frame_ends(count: int, frames: int = MAX_FRAMES) -> np.ndarray:
    """How many poses each frame shows: at most ``frames`` frames, the last with all."""
    if count <= 1:
        return np.array([count])
    return np.unique(np.linspace(1, count, min(frames, count)).round().astype(np.int64))


def drive_gif(
    grid: Grid,
    poses: np.ndarray,
    *,
    planned: np.ndarray | None,
    start: tuple[float, ...],
    goal: tuple[float, ...],
    radius: float,
) -> bytes:
    """An animated GIF of the drive (looping)."""
    import io

    from PIL import Image

    grid = _window(grid, poses, planned, start, goal)
    geometry = PixelGeometry.fit(
        grid.width, grid.height, min_side=GIF_MIN_SIDE, max_side=GIF_MAX_SIDE
    )
    background = _canvas(grid, geometry, _background(grid, planned, start, goal)).rgb()
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    frames = []
    for end in frame_ends(len(poses)):
        canvas = Canvas(grid, geometry)
        canvas.fill_pixels(background.copy())
        TrajectoryLayer(poses[:end], radius).draw(canvas)
        frames.append(canvas.image().convert("P", palette=Image.Palette.ADAPTIVE, colors=64))
    durations = [GIF_FRAME_MS] * (len(frames) - 1) + [GIF_LAST_FRAME_MS]
    out = io.BytesIO()
    frames[0].save(
        out, format="GIF", save_all=True, append_images=frames[1:], duration=durations, loop=0
    )
    return out.getvalue()


__all__ = ["MAX_FRAMES", "drive_gif", "drive_png", "frame_ends", "shown_part"]
