"""movingai kind on small texts: terrain letters, line ends, orientation, resolution."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import TypeAdapter

from wayplan.grid import Grid
from wayplan.maps import decode_map
from wayplan.models import MapSpec

SPEC = TypeAdapter(MapSpec)

ROWS = ["..@T", "GSWO", "...."]


def text(rows: list[str], newline: str = "\n", final: bool = True) -> str:
    header = ["type octile", f"height {len(rows)}", f"width {len(rows[0])}", "map"]
    return newline.join(header + rows) + (newline if final else "")


def decode(body: str, **extra: object) -> Grid:
    grid = decode_map(
        SPEC.validate_python({"kind": "movingai", "text": body, **extra}), max_cells=1000
    )
    assert isinstance(grid, Grid)
    return grid


def test_terrain_letters_and_first_row_is_y_0() -> None:
    grid = decode(text(ROWS))
    assert grid.cost.tolist() == [
        [0, 0, 254, 254],
        [0, 0, 254, 254],  # G and S (swamp) free; W (water) and O walls for a ground robot
        [0, 0, 0, 0],
    ]
    assert (grid.width, grid.height, grid.resolution) == (4, 3, 1.0)
    assert grid.origin.x == grid.origin.y == grid.origin.yaw == 0.0


@pytest.mark.parametrize("newline", ["\n", "\r\n"])
@pytest.mark.parametrize("final", [True, False])
def test_line_ends_and_final_newline(newline: str, final: bool) -> None:
    np.testing.assert_array_equal(decode(text(ROWS, newline, final)).cost, decode(text(ROWS)).cost)


def test_trailing_blank_lines_are_ignored() -> None:
    np.testing.assert_array_equal(decode(text(ROWS) + "\n\n").cost, decode(text(ROWS)).cost)


def test_resolution_comes_from_the_spec() -> None:
    grid = decode(text(ROWS), resolution=0.25)
    assert grid.resolution == 0.25
    assert grid.cell_to_world(1, 2) == pytest.approx((0.375, 0.625))
