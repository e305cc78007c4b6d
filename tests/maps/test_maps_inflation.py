"""inflate() against a brute-force reference: distance <= radius between cell centres."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from wayplan.grid import INSCRIBED, LETHAL, UNKNOWN, Grid, Origin
from wayplan.maps import inflate

# Radii in cells; whole numbers hit cell centres exactly (distance 1, 2, 3 and 5 = 3-4-5).
RADII_CELLS = [0.0, 0.5, 1.0, 1.2, 1.5, 2.0, 2.3, 3.0, 5.0]


def reference_inflate(cost: np.ndarray, radius_cells: float) -> np.ndarray:
    """Plain loops: a non-lethal cell within radius (squared, exact) of a lethal centre."""
    out = cost.copy()
    height, width = cost.shape
    lethal = [(y, x) for y in range(height) for x in range(width) if cost[y, x] == LETHAL]
    for y in range(height):
        for x in range(width):
            if cost[y, x] == LETHAL:
                continue
            if any((y - ly) ** 2 + (x - lx) ** 2 <= radius_cells**2 for ly, lx in lethal):
                out[y, x] = INSCRIBED
    return out


grids = arrays(
    np.uint8,
    st.tuples(st.integers(1, 12), st.integers(1, 12)),
    elements=st.sampled_from([0, 0, 0, 0, 40, 252, 253, 254, 255]),
)


@settings(derandomize=True, max_examples=50, deadline=None)
@given(
    cost=grids,
    radius_cells=st.sampled_from(RADII_CELLS),
    resolution=st.sampled_from([1.0, 0.05, 0.1, 0.03]),
)
def test_inflate_matches_brute_force(
    cost: np.ndarray, radius_cells: float, resolution: float
) -> None:
    grid = Grid(cost.copy(), resolution, Origin(1.0, -2.0, 0.25))
    inflated = inflate(grid, radius_cells * resolution)
    np.testing.assert_array_equal(inflated.cost, reference_inflate(cost, radius_cells))
    assert (inflated.resolution, inflated.origin) == (grid.resolution, grid.origin)
    assert not inflated.cost.flags.writeable


def test_radius_zero_is_a_no_op() -> None:
    grid = Grid(np.array([[0, 254, 0]], np.uint8), 0.05)
    assert inflate(grid, 0.0) is grid


def test_decimal_radius_reaches_whole_cells() -> None:
    # 0.15 / 0.05 is 2.9999999999999996 in floating point; the cell 3 away is still blocked.
    cost = np.zeros((1, 8), np.uint8)
    cost[0, 0] = LETHAL
    inflated = inflate(Grid(cost, 0.05), 0.15)
    assert inflated.cost[0].tolist() == [254, 253, 253, 253, 0, 0, 0, 0]


def test_unknown_cells_are_not_obstacles_but_can_be_blocked() -> None:
    cost = np.array([[255, 0, 0, 254, 0]], np.uint8)
    inflated = inflate(Grid(cost, 1.0), 1.0)
    assert inflated.cost[0].tolist() == [255, 0, 253, 254, 253]
    assert inflate(Grid(cost, 1.0), 3.0).cost[0].tolist() == [253, 253, 253, 254, 253]


def test_no_lethal_cells_returns_the_grid() -> None:
    grid = Grid(np.full((3, 3), UNKNOWN, np.uint8), 0.05)
    assert inflate(grid, 1.0) is grid


def test_negative_radius_is_rejected() -> None:
    with pytest.raises(ValueError, match="radius"):
        inflate(Grid(np.zeros((2, 2), np.uint8)), -0.1)
