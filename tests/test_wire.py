"""The wire pieces of a result: the compiled JSON row writer, base64 arrays, the size
bound and field downsampling, each against an independent computation."""

from __future__ import annotations

import base64
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from wayplan import wire

finite = st.floats(min_value=-1e9, max_value=1e9, allow_nan=False, allow_infinity=False)


def parse_poses(text: bytes) -> np.ndarray:
    rows = json.loads(text)
    assert all(list(row) == ["x", "y", "yaw"] for row in rows)
    return np.array([[row["x"], row["y"], row["yaw"]] for row in rows]).reshape(-1, 3)


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 40), st.just(3)), elements=finite))
def test_pose_rows_parse_to_within_a_micrometre(values: np.ndarray) -> None:
    text = bytes(wire.json_rows(values, wire.POSE_ROW))
    assert b"NaN" not in text and b"Infinity" not in text
    assert np.allclose(parse_poses(text), values, rtol=0, atol=1e-6)
    assert len(text) <= wire.json_rows_bound(values, wire.POSE_ROW)


def micrometre_text(value: float) -> bytes:
    """The writer's fixed-point text of ``value``, from Python integers."""
    scaled = int(np.rint(value * 1e6))
    whole, frac = divmod(abs(scaled), 10**6)
    digits = f"{frac:06d}".rstrip("0") or "0"
    return f"{'-' if scaled < 0 else ''}{whole}.{digits}".encode()


# The range the compiled writer takes (beyond it, Python's float repr).
fixed_point = st.floats(
    min_value=-wire.FIXED_POINT_LIMIT,
    max_value=wire.FIXED_POINT_LIMIT,
    exclude_min=True,
    exclude_max=True,
)


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 40), st.just(3)), elements=fixed_point))
def test_pose_rows_are_the_micrometre_text_of_each_value(values: np.ndarray) -> None:
    """Byte for byte: the sign, the whole part's digits and the trailing zeros are
    worked out without branches, so each gets an independent check."""
    expected = b",".join(
        b'{"x":%s,"y":%s,"yaw":%s}' % tuple(micrometre_text(v) for v in row) for row in values
    )
    assert bytes(wire.json_rows(values, wire.POSE_ROW)) == b"[" + expected + b"]"


# Few values, so that a column often repeats the row above (a straight run of a path),
# some of them different floats with the same micrometre text.
_REPEATING = st.sampled_from([0.0, -0.0, 1.5, -1.5, 2.0, 2.0000004, 1.999_999_6, -3.141593, 1e6])


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 60), st.just(3)), elements=_REPEATING))
def test_a_repeated_value_is_written_as_the_first_time(values: np.ndarray) -> None:
    """A column equal to the row before copies that row's text: the bytes must be the
    ones worked out afresh, the cells' integers as well."""
    expected = b",".join(
        b'{"x":%s,"y":%s,"yaw":%s}' % tuple(micrometre_text(v) for v in row) for row in values
    )
    assert bytes(wire.json_rows(values, wire.POSE_ROW)) == b"[" + expected + b"]"
    cells = np.rint(values[:, :2]).astype(np.int64)
    assert json.loads(bytes(wire.json_rows(cells, wire.CELL_ROW))) == cells.tolist()


@settings(max_examples=100, deadline=None)
@given(
    arrays(
        np.int64,
        st.tuples(st.integers(0, 40), st.just(2)),
        elements=st.integers(-(2**31), 2**31 - 1),
    )
)
def test_cell_rows_are_exact_integers(cells: np.ndarray) -> None:
    text = bytes(wire.json_rows(cells, wire.CELL_ROW))
    assert json.loads(text) == cells.tolist()
    assert len(text) <= wire.json_rows_bound(cells, wire.CELL_ROW)


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (0.0, b"0.0"),
        (-0.0, b"0.0"),
        (-4e-7, b"0.0"),  # rounds to zero: no "-0.0"
        (-0.5, b"-0.5"),
        (1.25, b"1.25"),
        (2.0000004, b"2.0"),
        (2.0000006, b"2.000001"),
        (-123456.789, b"-123456.789"),
        (999999999.5, b"999999999.5"),
        (-999999999.000001, b"-999999999.000001"),
        (1e9, b"1000000000.0"),  # float repr from here on
    ],
)
def test_fixed_point_edge_cases(value: float, text: bytes) -> None:
    row = bytes(wire.json_rows(np.array([[value, 0.0, 0.0]]), wire.POSE_ROW))
    assert row == b'[{"x":' + text + b',"y":0.0,"yaw":0.0}]'


def test_values_beyond_fixed_point_go_through_float_repr_and_never_as_nan() -> None:
    values = np.array([[1e15, -3e200, 0.5], [math.nan, math.inf, 1.0]])
    text = bytes(wire.json_rows(values, wire.POSE_ROW))
    assert b"NaN" not in text and b"Infinity" not in text
    rows = json.loads(text)
    assert rows[0] == {"x": 1e15, "y": -3e200, "yaw": 0.5}
    assert rows[1] == {"x": None, "y": None, "yaw": 1.0}
    assert len(text) == wire.json_rows_bound(values, wire.POSE_ROW)


@settings(max_examples=100, deadline=None)
@given(
    arrays(
        np.int64,
        st.tuples(st.integers(0, 40), st.just(1)),
        elements=st.integers(-(2**63), 2**63 - 1) | st.integers(-1000, 10**9),
    )
)
def test_id_rows_are_exact_integers_beyond_float_precision(ids: np.ndarray) -> None:
    text = bytes(wire.json_rows(ids, wire.ID_ROW))
    assert json.loads(text) == ids[:, 0].tolist()
    assert len(text) <= wire.json_rows_bound(ids, wire.ID_ROW)


def test_empty_rows() -> None:
    assert bytes(wire.json_rows(np.zeros((0, 3)), wire.POSE_ROW)) == b"[]"
    assert bytes(wire.json_rows(np.zeros((0, 2), dtype=np.int64), wire.CELL_ROW)) == b"[]"


def test_nav_pose_rows_are_pose_stamped_messages() -> None:
    text = bytes(wire.json_rows(np.array([[1.5, -2.0, 0.25, 0.75]]), wire.NAV_POSE_ROW))
    assert json.loads(text) == [
        {
            "pose": {
                "position": {"x": 1.5, "y": -2.0, "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.25, "w": 0.75},
            }
        }
    ]


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 30), st.just(3)), elements=finite))
def test_base64_round_trip_is_exact(values: np.ndarray) -> None:
    text = wire.b64_array(values, "<f8")
    assert len(text) + 2 == wire.b64_size(values.size, "<f8")
    assert np.array_equal(wire.from_b64(text, "<f8", 3), values)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200), st.sampled_from(["<i4", "<f8", "u1"]))
def test_the_compiled_base64_part_is_python_base64_in_quotes(data: bytes, dtype: str) -> None:
    """Every length mod 3 (the padding cases), written at an offset inside a larger
    buffer as a reply writes it, with the bytes around it untouched."""
    size = np.dtype(dtype).itemsize
    values = np.frombuffer(data[: len(data) // size * size], dtype=dtype)
    part = wire.b64_part(values, dtype)
    out = np.full(part.bound + 10, 7, dtype=np.uint8)
    written = part.write(out[5:])
    assert written == part.bound == wire.b64_size(values.size, dtype)
    assert out[5 : 5 + written].tobytes() == b'"' + base64.b64encode(values.tobytes()) + b'"'
    assert (out[:5] == 7).all() and (out[5 + written :] == 7).all()


def test_base64_of_the_wrong_length_is_refused() -> None:
    with pytest.raises(ValueError, match="whole number"):
        wire.from_b64(wire.b64_array(np.zeros(5), "<f8"), "<f8", 3)
    with pytest.raises(ValueError, match="base64"):
        wire.from_b64("not base64!", "<f8", 3)


def naive_downsample(field: np.ndarray, factor: int) -> np.ndarray:
    h, w = field.shape
    out = np.zeros((math.ceil(h / factor), math.ceil(w / factor)))
    for by in range(out.shape[0]):
        for bx in range(out.shape[1]):
            block = field[by * factor : (by + 1) * factor, bx * factor : (bx + 1) * factor]
            reachable = block[block >= 0]
            out[by, bx] = reachable.mean() if reachable.size else -1.0
    return out


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 23),
    st.integers(1, 23),
    st.integers(1, 30),
    st.integers(1, 30),
    st.integers(0, 2**32 - 1),
)
def test_downsampling_matches_a_block_mean(
    w: int, h: int, max_w: int, max_h: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    field = np.where(rng.random((h, w)) < 0.3, -1.0, rng.uniform(0, 50, (h, w)))
    shrunk, factor = wire.downsample_field(field, (max_w, max_h))
    assert factor == max(1, math.ceil(w / max_w), math.ceil(h / max_h))
    assert shrunk.shape[1] <= max_w and shrunk.shape[0] <= max_h
    assert np.allclose(shrunk, naive_downsample(field, factor))


def test_rows_read_as_a_sequence() -> None:
    rows = wire.Rows(np.array([[1, 2], [3, 4]]), lambda r: (int(r[0]), int(r[1])))
    assert rows == [(1, 2), (3, 4)] and rows == [(1, 2), (3, 4)]
    assert rows[-1] == (3, 4) and rows[:1] == [(1, 2)] and len(rows) == 2
    assert rows != [(1, 2)]


# ------------------------------------------------- a reply written side by side


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 3000),
    st.sampled_from(["json", "base64", "nav_msgs"]),
    st.integers(0, 2**32 - 1),
)
def test_a_reply_written_side_by_side_is_the_text_written_in_order(
    n: int, form: str, seed: int
) -> None:
    """Large replies are written by two threads, each part split in two at the start
    of its bound's room and closed up after: the bytes must be those of one writer
    going left to right, for every path form (values wide enough to vary the row
    lengths, so the closing up moves text)."""
    from wayplan import replies
    from wayplan.models import NavPath, PathModel

    rng = np.random.default_rng(seed)
    cells = rng.integers(0, 10 ** rng.integers(1, 7), (n, 2))
    poses = rng.uniform(-(10.0 ** rng.integers(0, 5)), 10.0**4, (n, 3))
    path = PathModel.from_arrays(cells, poses, encoding="base64" if form == "base64" else "json")
    if form == "nav_msgs":
        path = NavPath.from_arrays(poses, frame_id="map", stamp_s=1.5)
    pieces = replies._pieces(path)
    bound = replies._bound(pieces)
    in_order, side_by_side = np.empty(bound, np.uint8), np.empty(bound, np.uint8)
    length = replies._write_in_order(pieces, in_order)
    assert replies._write_side_by_side(pieces, side_by_side) == length
    assert bytes(side_by_side[:length]) == bytes(in_order[:length])
    json.loads(bytes(in_order[:length]))  # and it is JSON
