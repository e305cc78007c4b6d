"""The compiled reading of a graph's row lists (maps/graph_rows.py) against the general
path (pydantic, then decode_graph): the same Graph, or a fall back to that path.

Bodies are written here with random formatting (spacing, key order, number forms), so
the scanner is checked on text no serializer of ours produced."""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np
import pydantic_core
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wayplan.errors import RequestError
from wayplan.maps import decode_map
from wayplan.maps.graph_rows import lift_graph_rows
from wayplan.models import PlanRequest
from wayplan.transports import codec

LIMITS = {"max_cells": 10**9, "max_graph_elements": 10**9}
SPACES = st.sampled_from(["", "", "", " ", "\n", "\t", " \r\n  "])


def general(body: bytes) -> Any:
    """The general path: the Graph, or the error (type and message) it gives."""
    try:
        request = codec.decode(PlanRequest, pydantic_core.from_json(body))
        return decode_map(request.map, **LIMITS)
    except RequestError as exc:
        return (type(exc).__name__, exc.message)


def lifted(body: bytes) -> Any:
    """The body through the scanner (None if it falls back), then pydantic and decode."""
    lift = lift_graph_rows(body, min_bytes=0)
    if lift is None:
        return None
    slim, rows = lift
    try:
        request = codec.decode(PlanRequest, pydantic_core.from_json(slim))
        rows.restore(request)
        return decode_map(request.map, **LIMITS)
    except RequestError as exc:
        return (type(exc).__name__, exc.message)


def same(a: Any, b: Any) -> bool:
    if isinstance(a, tuple) or isinstance(b, tuple):
        return a == b
    return (
        a.ids == b.ids
        and a.directed == b.directed
        and all(
            np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True)
            for f in ("indptr", "indices", "weights", "xy")
        )
        and [np.signbit(v) for v in a.weights] == [np.signbit(v) for v in b.weights]
    )


def check(body: bytes) -> Any:
    """The scanner's outcome equals the general path's; returns it (None: fell back)."""
    fast = lifted(body)
    if fast is not None:
        assert same(fast, general(body)), body[:300]
    return fast


# ----------------------------------------------------------- writing bodies


@st.composite
def number_text(draw, value: float) -> str:
    """One of the JSON spellings of ``value`` (some exact for the scanner, some not)."""
    if value == int(value) and abs(value) < 1e15:
        forms = [str(int(value)), f"{value:.1f}", f"{int(value)}e0", f"{value:.3E}"]
    else:
        forms = [repr(value), f"{value:.17g}", f"{value:e}", f"{value:.20f}"]
    return draw(st.sampled_from(forms))


@st.composite
def member(draw, key: str, text: str) -> str:
    return f'{draw(SPACES)}"{key}"{draw(SPACES)}:{draw(SPACES)}{text}{draw(SPACES)}'


@st.composite
def row(draw, members: list[tuple[str, str]]) -> str:
    members = draw(st.permutations(members))
    parts = [draw(member(key, text)) for key, text in members]
    return "{" + ",".join(parts) + "}"


@st.composite
def graph_body(draw) -> bytes:
    n = draw(st.integers(1, 30))
    ids = draw(st.lists(st.integers(-(10**12), 10**12), min_size=n, max_size=n, unique=True))
    positions = draw(st.sampled_from(["all", "none", "some", "null"]))
    coordinate = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
    nodes = []
    for i, node in enumerate(ids):
        members = [("id", str(node))]
        if positions == "all" or (positions == "some" and i % 2):
            members += [("x", draw(number_text(draw(coordinate))))]
            members += [("y", draw(number_text(draw(coordinate))))]
        elif positions == "null":
            members += [("x", "null"), ("y", "null")]
        nodes.append(draw(row(members)))
    edges = []
    for _ in range(draw(st.integers(0, 40))):
        a, b = draw(st.sampled_from(ids)), draw(st.sampled_from(ids))
        cost = draw(st.sampled_from([0.0, 1.0, 0.5, 2.25, 1e-3, 123456.789, 7.0]))
        members = [("from", str(a)), ("to", str(b)), ("cost", draw(number_text(cost)))]
        edges.append(draw(row(members)))
    space = draw(SPACES)
    graph = [
        ("kind", '"graph"'),
        ("nodes", "[" + space + f",{space}".join(nodes) + space + "]"),
        ("edges", "[" + f",{space}".join(edges) + "]"),
        ("directed", draw(st.sampled_from(["true", "false"]))),
    ]
    top = [
        ("map", draw(row(graph))),
        ("start", json.dumps({"node": draw(st.sampled_from(ids))})),
        ("goal", json.dumps({"node": draw(st.sampled_from(ids))})),
        ("planner", '"dijkstra"'),
    ]
    return draw(row(top)).encode()


# ------------------------------------------------------------------- tests


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(graph_body())
def test_the_scanner_gives_the_general_paths_graph_or_falls_back(body: bytes) -> None:
    check(body)


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_plainly_written_rows_take_the_scanner(data) -> None:
    """Integer ids and the numbers json.dumps writes (short reprs, or all 17 digits
    of a computed value) are read, not sent back to the general path."""
    n = data.draw(st.integers(1, 20))
    coordinate = st.floats(-1e4, 1e4, allow_nan=False)
    if data.draw(st.booleans()):
        coordinate = coordinate.map(lambda v: round(v, 3))
    nodes = [{"id": i, "x": data.draw(coordinate), "y": data.draw(coordinate)} for i in range(n)]
    edges = [{"from": i, "to": (i + 1) % n, "cost": abs(data.draw(coordinate))} for i in range(n)]
    body = json.dumps(
        {
            "map": {"kind": "graph", "nodes": nodes, "edges": edges},
            "start": {"node": 0},
            "goal": {"node": n - 1},
        }
    ).encode()
    assert check(body) is not None


@settings(max_examples=500, deadline=None)
@given(
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from(["{!r}", "{:.17g}", "{:e}", "{:.6f}", "{:.3E}", "{:.0f}"]),
)
def test_a_number_read_is_the_double_python_reads(value: float, form: str) -> None:
    text = form.format(value)
    body = (
        '{"map":{"kind":"graph","nodes":[{"id":0,"x":' + text + ',"y":0}],"edges":[]},'
        '"start":{"node":0},"goal":{"node":0}}'
    ).encode()
    lift = lift_graph_rows(body, min_bytes=0)
    if lift is not None:
        x = lift[1].nodes.x[0]
        assert struct.pack("<d", x) == struct.pack("<d", float(text)), text


BASE = {
    "kind": "graph",
    "nodes": [{"id": 0}, {"id": 1}],
    "edges": [{"from": 0, "to": 1, "cost": 1}],
}


def body_of(graph_text: str, rest: str = '"start":{"node":0},"goal":{"node":1}') -> bytes:
    return ('{"map":' + graph_text + "," + rest + "}").encode()


FALLS_BACK = {
    "string ids": '{"kind":"graph","nodes":[{"id":"a"},{"id":1}],"edges":[]}',
    "an escaped key": '{"kind":"graph","nodes":[{"\\u0069d":0}],"edges":[]}',
    "an escaped map key": '{"kind":"graph","\\u006eodes":[{"id":0}],"nodes":[],"edges":[]}',
    "an unknown key": '{"kind":"graph","nodes":[{"id":0,"z":1}],"edges":[]}',
    "a key twice": '{"kind":"graph","nodes":[{"id":0,"id":1}],"edges":[]}',
    "nodes twice": '{"kind":"graph","nodes":[],"nodes":[{"id":0}],"edges":[]}',
    "a missing id": '{"kind":"graph","nodes":[{"x":1,"y":2}],"edges":[]}',
    "a missing cost": '{"kind":"graph","nodes":[{"id":0}],"edges":[{"from":0,"to":0}]}',
    "a negative cost": '{"kind":"graph","nodes":[{"id":0}],"edges":[{"from":0,"to":0,"cost":-1}]}',
    "a fractional id": '{"kind":"graph","nodes":[{"id":1.0}],"edges":[]}',
    "an id of 19 digits": '{"kind":"graph","nodes":[{"id":9223372036854775807}],"edges":[]}',
    "1e400": '{"kind":"graph","nodes":[{"id":0,"x":1e400,"y":0}],"edges":[]}',
    "a leading zero": '{"kind":"graph","nodes":[{"id":01}],"edges":[]}',
    "true as an id": '{"kind":"graph","nodes":[{"id":true}],"edges":[]}',
    "a nested value": '{"kind":"graph","nodes":[{"id":0,"x":[1],"y":0}],"edges":[]}',
    "an empty row": '{"kind":"graph","nodes":[{}],"edges":[]}',
    "a trailing comma": '{"kind":"graph","nodes":[{"id":0},],"edges":[]}',
    "columns": '{"kind":"graph","nodes":{"id":[0,1]},"edges":[]}',
    "no edges": '{"kind":"graph","nodes":[{"id":0}]}',
    "a cut-off body": '{"kind":"graph","nodes":[{"id":0}],"edges":[{"from":0',
    "another kind": '{"kind":"grid","nodes":[{"id":0}],"edges":[]}',
    "another kind after the rows": '{"nodes":[{"id":0}],"edges":[],"kind":"costmap"}',
    "an escaped kind": '{"kind":"gr\\u0061ph","nodes":[{"id":0}],"edges":[]}',
}


@pytest.mark.parametrize("graph_text", FALLS_BACK.values(), ids=FALLS_BACK.keys())
def test_what_the_scanner_cannot_read_exactly_goes_the_general_way(graph_text: str) -> None:
    assert lift_graph_rows(body_of(graph_text), min_bytes=0) is None


@pytest.mark.parametrize(
    "text",
    ["0.30000000000000004", "1.2345678901234567891", "1e23", "-2.5e-300", "123456789012345678901"],
)
def test_numbers_beyond_one_ieee_operation_are_converted_from_their_text(text: str) -> None:
    """Left to numpy (in C, correctly rounded), not to the general path."""
    body = body_of('{"kind":"graph","nodes":[{"id":0,"x":' + text + ',"y":0}],"edges":[]}')
    lift = lift_graph_rows(body, min_bytes=0)
    assert lift is not None
    assert struct.pack("<d", lift[1].nodes.x[0]) == struct.pack("<d", float(text))
    check(body)


def test_a_second_map_falls_back_since_the_last_one_wins() -> None:
    first = json.dumps(BASE)
    body = body_of(first, '"map":' + first + ',"start":{"node":0},"goal":{"node":1}')
    assert lift_graph_rows(body, min_bytes=0) is None


@pytest.mark.parametrize(
    "graph_text",
    [
        '{"kind":"graph","nodes":[{"id":0},{"id":0}],"edges":[]}',  # duplicate ids
        '{"kind":"graph","nodes":[{"id":0}],"edges":[{"from":0,"to":5,"cost":1}]}',
        '{"kind":"graph","nodes":[{"id":0,"x":1},{"id":1}],"edges":[]}',  # half a position
        '{"kind":"graph","nodes":[],"edges":[]}',  # no node
        '{"nodes":[{"id":0}],"edges":[]}',  # no kind
    ],
)
def test_errors_are_the_general_paths_word_for_word(graph_text: str) -> None:
    body = body_of(graph_text)
    assert lift_graph_rows(body, min_bytes=0) is not None  # read, then refused
    fast, slow = lifted(body), general(body)
    assert isinstance(slow, tuple) and fast == slow


def test_the_codec_takes_the_scanner_for_a_large_body() -> None:
    n = 5000  # about 300 KB of rows
    nodes = [{"id": i, "x": float(i), "y": 0.0} for i in range(n)]
    edges = [{"from": i, "to": i + 1, "cost": 1.0} for i in range(n - 1)]
    request = {
        "map": {"kind": "graph", "nodes": nodes, "edges": edges},
        "start": {"node": 0},
        "goal": {"node": n - 1},
        "planner": "astar",
    }
    body = json.dumps(request).encode()
    decoded = codec.decode(PlanRequest, body)
    assert isinstance(decoded.map.nodes.id, np.ndarray)  # the columns the scanner read
    assert same(decode_map(decoded.map, **LIMITS), general(body))


def test_the_columns_cost_at_most_three_bytes_per_body_byte() -> None:
    """Braces alone ("{}" rows) cannot buy more columns than a row's minimal size
    allows, and the scanner refuses them."""
    rows = "[" + ",".join(["{}"] * 100_000) + "]"
    body = body_of('{"kind":"graph","nodes":' + rows + ',"edges":[]}')
    assert lift_graph_rows(body, min_bytes=0) is None
