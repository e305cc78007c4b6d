"""The real maps in the shared data folder: Nav2's map_server maps and Moving AI benchmarks.

Expected values are computed here independently of wayplan.maps: a tiny PGM
reader and the thresholding rules written out from rosmaps/SOURCE.md, and a
character count for the Moving AI maps.
"""

from __future__ import annotations

import base64
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from wayplan.grid import Grid
from wayplan.maps import decode_map, load_map_file

MAX_CELLS = 25_000_000


def shared_data() -> Path:
    """/work/shared/data next to the repository, or $WAYPLAN_SHARED_DATA."""
    env = os.environ.get("WAYPLAN_SHARED_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[3] / "shared" / "data"


ROSMAPS = shared_data() / "rosmaps"
MOVINGAI = shared_data() / "movingai"
# The files SOURCE.md lists; named here so a missing file fails rather than vanishes.
NAV2_MAPS = ["tb3_sandbox", "depot", "depot_keepout", "warehouse"]
MOVINGAI_MAPS = [
    "8room_000.map",
    "AcrosstheCape.map",
    "Berlin_0_256.map",
    "arena.map",
    "den312d.map",
    "maze512-1-0.map",
    "random512-10-0.map",
]


def test_shared_data_is_present() -> None:
    assert ROSMAPS.is_dir() and MOVINGAI.is_dir(), (
        f"shared map data not found at {shared_data()} (set WAYPLAN_SHARED_DATA)"
    )
    assert sorted(p.name for p in MOVINGAI.glob("*.map")) == sorted(MOVINGAI_MAPS)
    for name in NAV2_MAPS:
        assert (ROSMAPS / f"{name}.yaml").is_file()


# ------------------------------------------------------------ reference code


def reference_pgm(data: bytes) -> np.ndarray:
    """Pixels of a binary P5 PGM with maxval 255, top row first; written from the Netpbm spec."""
    assert data[:2] == b"P5"
    fields: list[int] = []
    pos = 2
    while len(fields) < 3:
        char = data[pos : pos + 1]
        if char == b"#":
            pos = data.index(b"\n", pos) + 1
        elif char.isspace():
            pos += 1
        else:
            end = pos
            while data[end : end + 1].isdigit():
                end += 1
            fields.append(int(data[pos:end]))
            pos = end
    width, height, maxval = fields
    assert maxval == 255
    pos += 1  # the single whitespace byte after maxval
    return np.frombuffer(data[pos : pos + width * height], np.uint8).reshape(height, width)


def reference_class(pixel: int, params: dict) -> str:
    """SOURCE.md's trinary rule for one pixel."""
    p = pixel / 255 if params.get("negate") else (255 - pixel) / 255
    if p >= params["occupied_thresh"]:
        return "occupied"
    if p <= params["free_thresh"]:
        return "free"
    return "unknown"


CLASS_COST = {"free": 0, "occupied": 254, "unknown": 255}


def load_nav2(name: str) -> tuple[Grid, np.ndarray, dict]:
    params = yaml.safe_load((ROSMAPS / f"{name}.yaml").read_text())
    pixels = reference_pgm((ROSMAPS / params["image"]).read_bytes())
    grid = decode_map(load_map_file(ROSMAPS / f"{name}.yaml"), max_cells=MAX_CELLS)
    assert isinstance(grid, Grid)
    return grid, pixels, params


# --------------------------------------------------------------- Nav2 maps


@pytest.mark.parametrize("name", NAV2_MAPS)
def test_nav2_map_matches_reference_thresholding(name: str) -> None:
    grid, pixels, params = load_nav2(name)
    assert params.get("mode", "trinary") == "trinary"
    values, inverse = np.unique(pixels, return_inverse=True)
    classes = [reference_class(int(v), params) for v in values]
    counts = dict.fromkeys(CLASS_COST, 0)
    for cls, n in zip(classes, np.bincount(inverse.ravel()), strict=True):
        counts[cls] += int(n)
    expected = np.array([CLASS_COST[c] for c in classes], np.uint8)[inverse].reshape(pixels.shape)

    assert (grid.width, grid.height) == (pixels.shape[1], pixels.shape[0])
    assert grid.resolution == params["resolution"]
    assert (grid.origin.x, grid.origin.y, grid.origin.yaw) == tuple(params["origin"])
    assert int((grid.cost == 0).sum()) == counts["free"]
    assert int((grid.cost == 254).sum()) == counts["occupied"]
    assert int((grid.cost == 255).sum()) == counts["unknown"]
    np.testing.assert_array_equal(grid.cost, expected[::-1])


@pytest.mark.parametrize("name", NAV2_MAPS)
def test_nav2_map_is_flipped_so_cell_0_0_is_the_last_pgm_row(name: str) -> None:
    grid, pixels, params = load_nav2(name)
    assert grid.cost[0, 0] == CLASS_COST[reference_class(int(pixels[-1, 0]), params)]
    assert grid.cost[-1, -1] == CLASS_COST[reference_class(int(pixels[0, -1]), params)]
    # A row whose classes differ from its mirror row proves the flip is not a no-op.
    assert not np.array_equal(grid.cost, grid.cost[::-1])


def test_tb3_sandbox_world_and_cell_frames() -> None:
    grid, _, _ = load_nav2("tb3_sandbox")
    assert grid.world_to_cell(0.0, 0.0) == (200, 200)
    assert grid.world_to_cell(-10.0, -10.0) == (0, 0)
    assert grid.world_to_cell(9.19, 9.19) == (383, 383)  # 384 cells span -10 .. 9.2 m
    assert grid.cell_to_world(200, 200) == pytest.approx((0.025, 0.025))
    cells = np.array([[0, 0], [200, 200], [17, 301], [383, 383]])
    centres = grid.cells_to_world(cells)
    assert [grid.world_to_cell(x, y) for x, y in centres] == [tuple(c) for c in cells]


# --------------------------------------------------------- Moving AI maps


def reference_movingai(path: Path) -> tuple[int, int, list[str]]:
    lines = path.read_bytes().decode("ascii").replace("\r\n", "\n").split("\n")
    height = int(re.fullmatch(r"height (\d+)", lines[1]).group(1))
    width = int(re.fullmatch(r"width (\d+)", lines[2]).group(1))
    assert lines[3] == "map"
    return width, height, lines[4 : 4 + height]


@pytest.mark.parametrize("name", MOVINGAI_MAPS)
def test_movingai_map_loads_with_declared_size(name: str) -> None:
    width, height, rows = reference_movingai(MOVINGAI / name)
    grid = decode_map(load_map_file(MOVINGAI / name), max_cells=MAX_CELLS)
    assert isinstance(grid, Grid)
    assert (grid.width, grid.height) == (width, height)
    body = "".join(rows)
    assert int((grid.cost == 0).sum()) == body.count(".") + body.count("G") + body.count("S")
    assert int((grid.cost == 254).sum()) == sum(body.count(c) for c in "@OTW")
    # No flip: first text row is y = 0.
    assert [c == "." for c in rows[0]] == (grid.cost[0] == 0).tolist()


@pytest.mark.parametrize("name", MOVINGAI_MAPS)
def test_movingai_scenario_endpoints_are_free_cells(name: str) -> None:
    """Scenario (x, y) is column, row of the text; every start and goal must be passable."""
    grid = decode_map(load_map_file(MOVINGAI / name), max_cells=MAX_CELLS)
    lines = (MOVINGAI / f"{name}.scen").read_text().splitlines()[1:]
    rows = np.array([line.split("\t")[2:8] for line in lines if line.strip()], dtype=np.int64)
    assert (rows[:, 0] == grid.width).all() and (rows[:, 1] == grid.height).all()
    for x_col, y_col in ((2, 3), (4, 5)):
        assert (grid.cost[rows[:, y_col], rows[:, x_col]] == 0).all()


def test_berlin_crlf_without_final_newline() -> None:
    raw = (MOVINGAI / "Berlin_0_256.map").read_bytes()
    assert b"\r\n" in raw and not raw.endswith(b"\n")
    grid = decode_map(load_map_file(MOVINGAI / "Berlin_0_256.map"), max_cells=MAX_CELLS)
    assert (grid.width, grid.height) == (256, 256)
    assert grid.resolution == 1.0 and grid.origin.x == 0.0 and grid.origin.y == 0.0
    assert int((grid.cost == 0).sum()) == raw.count(b".") + raw.count(b"G")


def test_nav2_yaml_spec_carries_yaml_text_and_image_bytes() -> None:
    spec = load_map_file(ROSMAPS / "depot.yaml")
    assert spec.kind == "map_server"
    assert spec.yaml == (ROSMAPS / "depot.yaml").read_text()
    assert base64.b64decode(spec.image) == (ROSMAPS / "depot.pgm").read_bytes()
    assert math.isclose(decode_map(spec, max_cells=MAX_CELLS).resolution, 0.05)
