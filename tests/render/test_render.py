"""Pictures of plans, checked on the pixels of real PNG files read back with Pillow.

The pixel → cell mapping here is written out independently of the renderer: with
``s`` pixels per cell, pixel (column c, row r) shows cell (c // s, h - 1 - r // s),
grid row 0 at the bottom.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image
from reference.strategies import grid_cases
from reference.support import costmap_spec
from scipy import ndimage

from wayplan import render
from wayplan.engine import Engine, PlanOutcome
from wayplan.errors import InvalidRequest, PlanStatus
from wayplan.grid import INSCRIBED, LETHAL, UNKNOWN, Grid, Origin
from wayplan.models import PlanRequest
from wayplan.planners.base import GridProblem, PlannerOutput
from wayplan.render import palette
from wayplan.render.canvas import PixelGeometry
from wayplan.render.png import encode_rgb
from wayplan.settings import WayplanSettings

ENGINE = Engine(WayplanSettings(zenoh_enabled=False))


def read_png(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        assert image.format == "PNG"
        return np.array(image.convert("RGB"))


def cell_of_pixels(shape_px: tuple[int, int], grid: Grid) -> tuple[np.ndarray, np.ndarray, int]:
    """For an upscaled picture: per pixel row the grid row, per column the grid column."""
    height_px, width_px = shape_px
    scale = width_px // grid.width
    assert scale >= 1 and width_px == grid.width * scale and height_px == grid.height * scale
    rows = grid.height - 1 - np.arange(height_px) // scale
    cols = np.arange(width_px) // scale
    return rows, cols, scale


def centre_pixel(cell: tuple[int, int], grid: Grid, scale: int) -> tuple[int, int]:
    """(row, column) of the pixel at a cell's centre."""
    x, y = cell
    return (grid.height - 1 - y) * scale + scale // 2, x * scale + scale // 2


def plan(spec: dict, start, goal, **fields) -> PlanOutcome:
    request = PlanRequest.model_validate(
        {"map": spec, "start": {"cell": list(start)}, "goal": {"cell": list(goal)}, **fields}
    )
    return ENGINE.plan_outcome(request)


def write_png(outcome: PlanOutcome, tmp_path: Path, name: str = "plan.png") -> np.ndarray:
    path = tmp_path / name
    path.write_bytes(render.plan_png(outcome))
    return read_png(path)


def is_colour(pixels: np.ndarray, rgb: tuple[int, int, int]) -> np.ndarray:
    return np.all(pixels == np.array(rgb, dtype=np.uint8), axis=-1)


# ------------------------------------------------------------------ the map


def test_cell_colours_are_the_documented_ones_with_row_zero_at_the_bottom(tmp_path):
    cost = np.zeros((4, 6), dtype=np.uint8)
    cost[0, 1] = LETHAL  # bottom row of the picture
    cost[3, 2] = UNKNOWN  # top row
    cost[1, 3] = INSCRIBED
    cost[2, 4] = 126
    cost[2, 5] = 252
    outcome = plan(costmap_spec(cost), (0, 0), (5, 0))
    pixels = write_png(outcome, tmp_path)
    grid = outcome.grid
    rows, cols, scale = cell_of_pixels(pixels.shape[:2], grid)
    assert scale * max(grid.width, grid.height) >= render.MIN_SIDE
    # Every pixel away from the path and markers has its cell's cost colour...
    expected = palette.COST_TABLE[cost[rows][:, cols]]
    path_or_marker = (
        is_colour(pixels, palette.PATH_RGB)
        | is_colour(pixels, palette.START_RGB)
        | is_colour(pixels, palette.GOAL_RGB)
    )
    drawn = np.all(pixels == expected, axis=-1)
    assert (drawn | path_or_marker).mean() > 0.97  # marker outlines and antialiasing aside
    # ...and the documented colours sit where the cells are.
    for cell, rgb in (
        ((1, 0), palette.LETHAL_RGB),
        ((2, 3), palette.UNKNOWN_RGB),
        ((3, 1), palette.INSCRIBED_RGB),
        ((0, 3), palette.FREE_RGB),
    ):
        r, c = centre_pixel(cell, grid, scale)
        assert tuple(pixels[r, c]) == rgb, cell
    assert palette.LETHAL_RGB == (0, 0, 0) and palette.FREE_RGB == (255, 255, 255)
    # Costs shade from free towards COST_RGB, monotonically, never the free colour.
    r, c = centre_pixel((4, 2), grid, scale)
    low = pixels[r, c].astype(int)
    r, c = centre_pixel((5, 2), grid, scale)
    high = pixels[r, c].astype(int)
    assert tuple(high) == palette.COST_RGB
    assert np.all(high <= low) and np.all(low <= 255) and tuple(low) != palette.FREE_RGB


def test_inflation_shows_as_inscribed_cells(tmp_path):
    cost = np.zeros((21, 21), dtype=np.uint8)
    cost[10, 10] = LETHAL
    outcome = plan(costmap_spec(cost, resolution=0.1), (0, 0), (20, 20), robot={"radius": 0.25})
    pixels = write_png(outcome, tmp_path)
    _, _, scale = cell_of_pixels(pixels.shape[:2], outcome.grid)
    inflated = np.asarray(outcome.grid.cost) == INSCRIBED
    assert inflated.sum() > 8  # the radius reaches beyond the 8 neighbours
    for y, x in zip(*np.nonzero(inflated), strict=True):
        r, c = centre_pixel((int(x), int(y)), outcome.grid, scale)
        assert tuple(pixels[r, c]) == palette.INSCRIBED_RGB


# ------------------------------------------------------------------ the path


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(case=grid_cases(max_side=40))
def test_path_pixels_lie_on_traversable_cells_and_markers_sit_on_start_and_goal(tmp_path, case):
    outcome = plan(
        costmap_spec(case.grid.cost),
        case.start,
        case.goal,
        allow_unknown=bool(case.traversable[case.grid.cost == UNKNOWN].all())
        and bool((case.grid.cost == UNKNOWN).any()),
    )
    pixels = write_png(outcome, tmp_path)
    grid = outcome.grid
    rows, cols, scale = cell_of_pixels(pixels.shape[:2], grid)
    traversable = outcome.problem.traversable if outcome.problem else grid.traversable()
    on_path = is_colour(pixels, palette.PATH_RGB)
    under = traversable[rows][:, cols]
    assert not (on_path & ~under).any(), "a path pixel lies on a blocked cell"
    if outcome.result.status == PlanStatus.SUCCEEDED:
        cells = np.asarray(outcome.result.path.cells)
        if len(cells) >= 2:
            # Each cell's centre is on the line, unless a marker covers it.
            for cell in cells[1:-1].tolist():
                r, c = centre_pixel(tuple(cell), grid, scale)
                assert on_path[r, c] or tuple(pixels[r, c]) in (palette.START_RGB, palette.GOAL_RGB)
        # Path pixels are near the path's cells (a diagonal step's line crosses the
        # corner it passes, into the two side cells, which are free under the default
        # no_corner_cutting rule).
        path_cells = np.zeros(grid.cost.shape, dtype=bool)
        path_cells[cells[:, 1], cells[:, 0]] = True
        near = ndimage.binary_dilation(path_cells, structure=np.ones((3, 3)))
        assert not (on_path & ~near[rows][:, cols]).any()
    if outcome.problem is not None:
        start, goal = outcome.problem.start, outcome.problem.goal
        r, c = centre_pixel(goal, grid, scale)
        assert tuple(pixels[r, c]) == palette.GOAL_RGB  # drawn last: on top of the start
        if start != goal:
            r, c = centre_pixel(start, grid, scale)
            assert tuple(pixels[r, c]) == palette.START_RGB


def test_a_failed_plan_still_marks_start_and_goal(tmp_path):
    cost = np.zeros((9, 9), dtype=np.uint8)
    cost[:, 4] = LETHAL
    outcome = plan(costmap_spec(cost), (1, 1), (7, 7))
    assert outcome.result.status == PlanStatus.NO_VALID_PATH
    pixels = write_png(outcome, tmp_path)
    _, _, scale = cell_of_pixels(pixels.shape[:2], outcome.grid)
    assert not is_colour(pixels, palette.PATH_RGB).any()
    assert tuple(pixels[centre_pixel((1, 1), outcome.grid, scale)]) == palette.START_RGB
    assert tuple(pixels[centre_pixel((7, 7), outcome.grid, scale)]) == palette.GOAL_RGB


def test_a_plan_that_stopped_before_its_endpoints_shows_the_map(tmp_path):
    outcome = plan(costmap_spec(np.zeros((5, 5), np.uint8)), (9, 9), (1, 1))
    assert outcome.result.status == PlanStatus.START_OUTSIDE_MAP and outcome.problem is None
    pixels = write_png(outcome, tmp_path)
    assert is_colour(pixels, palette.FREE_RGB).all()


def test_a_graph_plan_has_no_picture():
    request = PlanRequest.model_validate(
        {
            "map": {
                "kind": "graph",
                "nodes": [{"id": "a"}, {"id": "b"}],
                "edges": [{"from": "a", "to": "b", "cost": 1.0}],
            },
            "start": {"node": "a"},
            "goal": {"node": "b"},
        }
    )
    with pytest.raises(InvalidRequest, match="grid map"):
        render.plan_png(ENGINE.plan_outcome(request))


# --------------------------------------------------------------- heat maps


def test_a_returned_field_is_a_heat_map_over_the_reached_cells(tmp_path):
    cost = np.zeros((12, 16), dtype=np.uint8)
    cost[:, 8] = LETHAL
    cost[6, 8] = 0  # one gap
    cost[:, 12] = LETHAL  # a region grassfire cannot reach from the goal
    outcome = plan(
        costmap_spec(cost), (1, 1), (6, 10), planner="grassfire", options={"return_field": True}
    )
    field = outcome.output.field
    pixels = write_png(outcome, tmp_path)
    grid = outcome.grid
    _, _, scale = cell_of_pixels(pixels.shape[:2], grid)
    base = palette.COST_TABLE[grid.cost]
    low, high = field[field >= 0].min(), field[field >= 0].max()
    for x, y in ((3, 9), (10, 2), (0, 0), (15, 11), (14, 5)):
        r, c = centre_pixel((x, y), grid, scale)
        if is_colour(pixels[r, c], palette.PATH_RGB) or (field[y, x] < 0 and x < 12):
            continue
        if field[y, x] < 0:  # unreached: the map as it is
            assert tuple(pixels[r, c]) == tuple(base[y, x])
        else:
            heat = palette.HEAT_TABLE[int((field[y, x] - low) * 255.0 / (high - low))]
            want = base[y, x] + (heat.astype(float) - base[y, x]) * 0.6
            assert np.abs(pixels[r, c].astype(float) - want).max() <= 2, (x, y)


def reference_heat_blend(
    under: np.ndarray, values: np.ndarray, mask: np.ndarray | None, alpha: float, geometry
) -> np.ndarray:
    """The heat map drawn independently: levels in float32 numpy from the range of the
    shown cells, then Pillow's composite of the palette colours over ``under``."""
    values = values.astype(np.float32)
    finite = np.isfinite(values)
    shown = finite if mask is None else finite & mask
    if not shown.any():
        return under
    low, high = float(values[shown].min()), float(values[shown].max())
    values = np.where(finite, values, np.float32(low))
    if high > low:
        level = np.clip((values - np.float32(low)) * np.float32(255.0 / (high - low)), 0, 255)
    else:
        level = np.full(values.shape, 255.0, dtype=np.float32)
    over = palette.HEAT_TABLE[level.astype(np.uint8)]
    flip = np.ix_(geometry.rows, geometry.cols)
    weight = np.uint8(round(alpha * 255))
    opacity = Image.fromarray((shown.astype(np.uint8) * weight)[flip])
    return np.array(Image.composite(Image.fromarray(over[flip]), Image.fromarray(under), opacity))


@pytest.mark.parametrize(
    ("shape", "dtype"),
    [((12, 16), np.float64), ((300, 400), np.int32), ((2500, 90), np.float32)],
    ids=["scaled-up", "one-to-one", "sampled-down"],
)
@pytest.mark.parametrize("masked", [True, False])
def test_the_heat_map_pass_matches_pillows_composite_of_the_palette(shape, dtype, masked):
    rng = np.random.default_rng(7)
    grid = Grid(rng.integers(0, 256, shape).astype(np.uint8))
    values = (rng.normal(size=shape) * 1e3).astype(dtype)
    if np.issubdtype(dtype, np.floating):
        values[rng.random(shape) < 0.05] = np.nan
        values[rng.random(shape) < 0.05] = -np.inf
    mask = rng.random(shape) < 0.7 if masked else None
    geometry = PixelGeometry.fit(grid.width, grid.height)
    under = render.render(grid, [render.BaseMapLayer()])
    drawn = render.render(grid, [render.BaseMapLayer(), render.HeatMapLayer(values, mask, 0.37)])
    np.testing.assert_array_equal(drawn, reference_heat_blend(under, values, mask, 0.37, geometry))
    one_value = np.full(shape, 5, dtype=dtype)  # no range: every shown cell the top colour
    drawn = render.render(grid, [render.BaseMapLayer(), render.HeatMapLayer(one_value, mask)])
    np.testing.assert_array_equal(
        drawn, reference_heat_blend(under, one_value, mask, 0.6, geometry)
    )


def test_per_cell_arrays_of_another_shape_are_refused_before_any_pixel_is_drawn():
    """The compiled passes index without bounds checks: a wrong shape is a ValueError."""
    from wayplan.render.canvas import Canvas

    grid = Grid(np.zeros((6, 9), dtype=np.uint8))
    canvas = Canvas(grid, PixelGeometry.fit(9, 6))
    render.BaseMapLayer().draw(canvas)
    before = canvas.rgb().copy()
    wrong = np.ones((9, 6), dtype=bool)
    with pytest.raises(ValueError, match="shape"):
        render.HeatMapLayer(np.ones((6, 9)), mask=wrong).draw(canvas)
    with pytest.raises(ValueError, match="shape"):
        render.HeatMapLayer(np.ones((6, 8))).draw(canvas)
    with pytest.raises(ValueError, match="shape"):
        canvas.blend(np.zeros((6, 9, 3), dtype=np.uint8), 0.5, wrong)
    with pytest.raises(ValueError, match="shape"):
        canvas.paint_table(np.zeros((5, 9), dtype=np.uint8), palette.COST_TABLE)
    with pytest.raises(ValueError, match="shape"):
        canvas.paint_table(grid.cost, palette.COST_TABLE[:255])
    np.testing.assert_array_equal(canvas.rgb(), before)


# ---------------------------------------------------- layers from a planner


class CrossLayer:
    """What a planner could add: a cross over one cell, in pixel coordinates."""

    def __init__(self, cell: tuple[int, int]) -> None:
        self.cell = cell

    def draw(self, canvas) -> None:
        ((x, y),) = canvas.cells_to_pixels(np.array([self.cell])).tolist()
        half = canvas.pixels_per_cell / 2
        canvas.draw.line((x - half, y, x + half, y), fill=(255, 0, 255), width=1)
        canvas.draw.line((x, y - half, x, y + half), fill=(255, 0, 255), width=1)


def test_a_planner_adds_its_own_layers_without_touching_the_renderer(tmp_path):
    grid = Grid(np.zeros((10, 10), dtype=np.uint8), 0.5, Origin(-1.0, 2.0, 0.0))
    problem = GridProblem(grid, grid.traversable(), (0, 0), (9, 9))
    marked = np.zeros((10, 10), dtype=bool)
    marked[4, 7] = True

    class PaintLayer:
        def draw(self, canvas) -> None:
            canvas.paint(marked, (10, 200, 10))

    output = PlannerOutput(
        expanded=0, cells=np.array([[0, 0], [1, 1]]), layers=[PaintLayer(), CrossLayer((2, 6))]
    )
    assert all(isinstance(layer, render.Layer) for layer in output.layers)
    outcome = PlanOutcome(
        ENGINE.plan_outcome(
            PlanRequest.model_validate(
                {
                    "map": costmap_spec(grid.cost),
                    "start": {"cell": [0, 0]},
                    "goal": {"cell": [1, 1]},
                }
            )
        ).result,
        grid,
        problem,
        output,
    )
    pixels = write_png(outcome, tmp_path)
    _, _, scale = cell_of_pixels(pixels.shape[:2], grid)
    assert tuple(pixels[centre_pixel((7, 4), grid, scale)]) == (10, 200, 10)
    assert tuple(pixels[centre_pixel((2, 6), grid, scale)]) == (255, 0, 255)


def test_world_points_land_on_their_cells_under_a_rotated_origin():
    grid = Grid(np.zeros((30, 40), dtype=np.uint8), 0.2, Origin(1.5, -2.0, 0.7))
    geometry = PixelGeometry.fit(grid.width, grid.height)
    canvas = render.Canvas(grid, geometry)
    cells = np.array([[0, 0], [39, 29], [12, 7], [3, 25]])
    world = grid.cells_to_world(cells)
    assert np.allclose(canvas.world_to_pixels(world), canvas.cells_to_pixels(cells))
    for (x, y), (fx, fy) in zip(
        world.tolist(), grid.world_to_cells_float(world).tolist(), strict=True
    ):
        assert np.allclose((fx, fy), grid.world_to_cell_float(x, y))


# ---------------------------------------------------------- size and PNG


@pytest.mark.parametrize(
    ("shape", "expected"),
    [
        ((5, 10), (260, 520)),
        ((1, 1), (512, 512)),
        ((1000, 1000), (1000, 1000)),
        ((700, 3000), (350, 1500)),
        ((3000, 300), (1500, 150)),
        ((1, 5000), (1, 1667)),
    ],
)
def test_small_maps_scale_up_whole_and_large_ones_are_capped(shape, expected):
    geometry = PixelGeometry.fit(shape[1], shape[0])
    assert (geometry.height, geometry.width) == expected
    assert geometry.height <= render.MAX_SIDE and geometry.width <= render.MAX_SIDE
    # Each pixel samples one cell; rows run down from the top (y up), columns right,
    # and the samples spread over the whole map.
    assert geometry.rows[0] == shape[0] - 1 and geometry.rows[-1] >= 0
    assert np.all(np.diff(geometry.rows) <= 0) and np.all(np.diff(geometry.cols) >= 0)
    assert geometry.cols[0] == 0 and geometry.cols[-1] <= shape[1] - 1
    step = -(-max(shape) // render.MAX_SIDE) if max(shape) > render.MAX_SIDE else 1
    assert geometry.rows[-1] < step and geometry.cols[-1] >= shape[1] - step


@settings(max_examples=30, deadline=None)
@given(height=st.integers(1, 40), width=st.integers(1, 40), seed=st.integers(0, 2**32 - 1))
def test_the_png_writer_round_trips_through_pillow(height, width, seed):
    rgb = np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)
    with Image.open(io.BytesIO(encode_rgb(rgb))) as image:
        image.load()
        assert image.mode == "RGB" and image.size == (width, height)
        assert np.array_equal(np.array(image), rgb)
