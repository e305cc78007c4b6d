"""occupancy_grid and costmap kinds: JSON and base64 data, byte signedness, thresholds."""

from __future__ import annotations

import base64

import numpy as np
import pytest
from pydantic import TypeAdapter

from wayplan.grid import Grid
from wayplan.maps import decode_map
from wayplan.models import MapSpec

SPEC = TypeAdapter(MapSpec)
MAX_CELLS = 1_000_000


def decode(**spec: object) -> Grid:
    grid = decode_map(SPEC.validate_python(spec), max_cells=MAX_CELLS)
    assert isinstance(grid, Grid)
    return grid


def reference_cost(value: int, lethal: int = 100) -> int:
    if value == -1:
        return 255
    return 254 if value >= lethal else round(value * 252 / lethal)


VALUES = np.random.default_rng(3).integers(-1, 101, size=7 * 9)


def test_json_and_base64_decode_to_the_same_grid() -> None:
    base = {
        "kind": "occupancy_grid",
        "width": 9,
        "height": 7,
        "resolution": 0.1,
        "origin": {"x": 1.0, "y": 2.0, "yaw": 0.3},
    }
    from_json = decode(**base, data=VALUES.tolist())
    as_bytes = base64.b64encode(VALUES.astype(np.int8).tobytes()).decode()
    from_b64 = decode(**base, encoding="base64", data=as_bytes)
    np.testing.assert_array_equal(from_json.cost, from_b64.cost)
    assert from_json.origin == from_b64.origin
    expected = np.array([reference_cost(int(v)) for v in VALUES], np.uint8).reshape(7, 9)
    np.testing.assert_array_equal(from_json.cost, expected)
    assert (from_json.resolution, from_json.origin.x, from_json.origin.y) == (0.1, 1.0, 2.0)
    assert from_json.origin.yaw == 0.3


def test_row_major_with_row_0_at_y_min() -> None:
    data = [0] * 6
    data[1 * 3 + 2] = 100  # index = y * width + x, x = 2, y = 1
    grid = decode(kind="occupancy_grid", width=3, height=2, data=data)
    assert grid.cost[1, 2] == 254
    assert int((grid.cost == 254).sum()) == 1


@pytest.mark.parametrize(
    "raw", [np.array([-1, 0, 100], np.int8).tobytes(), np.array([255, 0, 100], np.uint8).tobytes()]
)
def test_int8_and_uint8_bytes_both_mean_unknown(raw: bytes) -> None:
    grid = decode(
        kind="occupancy_grid",
        width=3,
        height=1,
        encoding="base64",
        data=base64.b64encode(raw).decode(),
    )
    assert grid.cost.tolist() == [[255, 0, 254]]


@pytest.mark.parametrize("lethal_threshold", [1, 50, 65, 99, 100])
def test_lethal_threshold(lethal_threshold: int) -> None:
    values = list(range(-1, 101))
    grid = decode(
        kind="occupancy_grid",
        width=len(values),
        height=1,
        data=values,
        lethal_threshold=lethal_threshold,
    )
    assert grid.cost[0].tolist() == [reference_cost(v, lethal_threshold) for v in values]
    assert grid.cost[0, 1] == 0  # 0 stays free
    assert grid.cost[0, 1 + lethal_threshold] == 254
    if lethal_threshold > 1:
        assert 0 < grid.cost[0, lethal_threshold] <= 252


def test_lethal_threshold_50_spot_values() -> None:
    grid = decode(
        kind="occupancy_grid", width=5, height=1, data=[0, 25, 49, 50, 100], lethal_threshold=50
    )
    assert grid.cost.tolist() == [[0, 126, 247, 254, 254]]


def test_costmap_values_pass_through_in_both_encodings() -> None:
    values = np.arange(256, dtype=np.uint8)
    from_json = decode(kind="costmap", width=16, height=16, data=values.tolist())
    from_b64 = decode(
        kind="costmap",
        width=16,
        height=16,
        encoding="base64",
        data=base64.b64encode(values.tobytes()).decode(),
    )
    np.testing.assert_array_equal(from_json.cost, values.reshape(16, 16))
    np.testing.assert_array_equal(from_b64.cost, values.reshape(16, 16))
    assert from_json.resolution == 0.05
