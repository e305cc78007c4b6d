"""Pictures of a drive, checked on the pixels: the trajectory layer puts its colour on
the cells the robot crossed and none elsewhere, the window keeps the map frame, an
animation stays within its frame bound; and the progress line on a terminal and in a
log."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from wayplan.grid import LETHAL, UNKNOWN, Grid, Origin
from wayplan.render import BaseMapLayer, palette, render
from wayplan.render.trajectory import TrajectoryLayer
from wayplan_sim.mission import Progress
from wayplan_sim.picture import MAX_FRAMES, drive_gif, drive_png, frame_ends, shown_part
from wayplan_sim.progress import ProgressLine


def _free(width: int = 40, height: int = 30, resolution: float = 0.1) -> Grid:
    return Grid(np.zeros((height, width), dtype=np.uint8), resolution, Origin())


def test_the_trajectory_is_drawn_over_the_cells_it_crosses_and_nowhere_else() -> None:
    grid = _free()  # 40 x 30 cells of 0.1 m; 512 / 40 = 13 pixels a cell
    poses = np.array([[0.5, 1.5, 0.0], [2.0, 1.5, 0.0], [3.0, 2.5, math.pi / 2]])
    rgb = render(grid, [BaseMapLayer(), TrajectoryLayer(poses[:2], 0.0)])
    scale = rgb.shape[1] // grid.width
    hit = np.all(rgb == palette.TRAJECTORY_RGB, axis=2)
    rows, cols = np.nonzero(hit)
    assert len(rows)
    # Pixel (c, r) shows cell (c // s, h - 1 - r // s): every coloured pixel is on row
    # 15 of cells (y = 1.5 m), between x = 0.5 and 2.0 m, give or take the line's width.
    cell_x, cell_y = cols // scale, grid.height - 1 - rows // scale
    assert set(cell_y.tolist()) <= {14, 15}
    assert cell_x.min() >= 4 and cell_x.max() <= 20
    # The body: a disc outline at the last pose, in its own colour.
    body = np.all(render(grid, [TrajectoryLayer(poses, 0.4)]) == palette.ROBOT_RGB, axis=2)
    rows, cols = np.nonzero(body)
    centre_x, centre_y = 30 * scale, (grid.height - 25) * scale
    assert abs((cols.min() + cols.max()) / 2 - centre_x) <= 2
    assert abs((rows.min() + rows.max()) / 2 - centre_y) <= scale / 2 + 2
    assert cols.max() - cols.min() == pytest.approx(2 * 4 * scale, abs=3)  # 0.4 m = 4 cells


@settings(max_examples=30, deadline=None)
@given(
    x0=st.integers(0, 30), y0=st.integers(0, 20), w=st.integers(1, 9), h=st.integers(1, 9),
    yaw=st.floats(-math.pi, math.pi), ox=st.floats(-5, 5), oy=st.floats(-5, 5),
)  # fmt: skip
def test_the_window_keeps_the_map_frame(x0, y0, w, h, yaw, ox, oy) -> None:
    """Known cells in a block of an unknown map: the window holds them (and a margin),
    and every map-frame point shows the same cell cost in the window as in the map."""
    cost = np.full((30, 40), UNKNOWN, dtype=np.uint8)
    cost[y0 : y0 + h, x0 : x0 + w] = 0
    cost[y0, x0] = LETHAL
    grid = Grid(cost, 0.1, Origin(ox, oy, yaw))
    window = shown_part(grid, np.zeros((0, 2)))
    assert window.width <= grid.width and window.height <= grid.height
    assert (window.cost != UNKNOWN).sum() == (grid.cost != UNKNOWN).sum()
    for i, j in [(x0, y0), (x0 + w - 1, y0 + h - 1)]:
        c, s = math.cos(yaw), math.sin(yaw)
        px, py = (i + 0.5) * 0.1, (j + 0.5) * 0.1  # a cell centre, then to the map frame
        x, y = ox + c * px - s * py, oy + s * px + c * py
        a, b = grid.world_to_cell(x, y)
        wa, wb = window.world_to_cell(x, y)
        assert grid.cost[b, a] == window.cost[wb, wa]


def test_frames_are_bounded_and_end_with_the_whole_drive() -> None:
    assert frame_ends(1).tolist() == [1]
    assert frame_ends(5).tolist() == [1, 2, 3, 4, 5]
    ends = frame_ends(10_000)
    assert len(ends) == MAX_FRAMES and ends[0] == 1 and ends[-1] == 10_000
    assert (np.diff(ends) > 0).all()


def test_a_long_drive_on_a_large_map_is_a_small_animation() -> None:
    grid = _free(2000, 1500, 0.05)  # 100 x 75 m
    s = np.linspace(0, 1, 5000)
    poses = np.column_stack([5 + 90 * s, 5 + 60 * s**2, np.zeros_like(s)])
    gif = drive_gif(grid, poses, planned=poses, start=(5, 5), goal=(95, 65), radius=0.3)
    with Image.open(io.BytesIO(gif)) as animation:
        assert animation.format == "GIF"
        assert 2 <= animation.n_frames <= MAX_FRAMES
        assert max(animation.size) <= 480
    png = drive_png(grid, poses, planned=None, start=(5, 5), goal=(95, 65), radius=0.3)
    with Image.open(io.BytesIO(png)) as picture:
        assert picture.format == "PNG" and max(picture.size) <= 2048


PROGRESS = Progress(t=1.5, pose=(0.0, 0.0, 0.0), speed=0.42, distance_left=3.21, mode="AVOIDING")


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_progress_line_is_rewritten_in_place() -> None:
    out = _Terminal()
    line = ProgressLine(out, "bug2")
    line(PROGRESS)
    line._next = 0.0  # the next update is due
    line(Progress(t=1.6, pose=(0, 0, 0), speed=0.4, distance_left=3.1, mode="HIT"))
    line.close()
    text = out.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and text.count("\n") == 1
    assert "3.21 m to go" in text and "0.42 m/s" in text and "AVOIDING" in text
    assert "bug2" in text


def test_in_a_log_it_is_one_line_a_second() -> None:
    out = io.StringIO()
    line = ProgressLine(out, "follow")
    for _ in range(50):  # within the same second: one line
        line(PROGRESS)
    line.close()
    assert out.getvalue().count("\n") == 1 and "\r" not in out.getvalue()
