"""Explicit graph specs -> Graph (CSR), decoded column by column with numpy.

Both wire forms (a list of rows, or an object of columns; docs/http.md) become the
same columns first: one Python list or one base64 string each. The element count is
checked against ``max_elements`` before any array is built from them, and every check
after that (duplicate ids, unknown endpoints, costs, positions) is vectorised; an
error quotes at most a few short values.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass

import numpy as np

from wayplan.errors import InvalidMap, MapTooLarge
from wayplan.graph import Graph, NodeIndex, id_array
from wayplan.kernels.b64 import decode_base64
from wayplan.models import GraphEdgeColumns, GraphMap, GraphNodeColumns

# ndarray: rows the wire scanner read into columns (maps/graph_rows.py).
Column = list | str | np.ndarray | None
_QUOTE_CHARS = 40


def _quote(value: Hashable) -> str:
    """A short repr for messages: ids and values can be anything a client sent."""
    text = repr(value.item() if isinstance(value, np.generic) else value)
    return text if len(text) <= _QUOTE_CHARS else text[: _QUOTE_CHARS - 3] + "..."


def _error(message: str, **details: object) -> InvalidMap:
    return InvalidMap(f"graph map: {message}", {"kind": "graph", **details})


@dataclass(frozen=True, slots=True)
class _Columns:
    ids: Column
    x: Column
    y: Column
    src: Column
    dst: Column
    cost: Column


def _columns(spec: GraphMap) -> _Columns:
    nodes, edges = spec.nodes, spec.edges
    if isinstance(nodes, GraphNodeColumns):
        ids, x, y = nodes.id, nodes.x, nodes.y
    else:
        ids = [node["id"] for node in nodes]
        x = [node.get("x") for node in nodes]
        y = [node.get("y") for node in nodes]
    if isinstance(edges, GraphEdgeColumns):
        src, dst, cost = edges.from_, edges.to, edges.cost
    else:
        src = [edge["from"] for edge in edges]
        dst = [edge["to"] for edge in edges]
        cost = [edge["cost"] for edge in edges]
    return _Columns(ids, x, y, src, dst, cost)


def _length(column: Column, itemsize: int = 8) -> int:
    """Elements in a column, without decoding it (base64: 4 characters per 3 bytes)."""
    if column is None:
        return 0
    if isinstance(column, str):
        return len(column) * 3 // 4 // itemsize
    return len(column)


def _check_size(spec: GraphMap, max_elements: int) -> None:
    """From the wire lengths alone, before any column or array is built."""
    nodes = len(spec.nodes) if isinstance(spec.nodes, list) else _length(spec.nodes.id)
    edges = len(spec.edges) if isinstance(spec.edges, list) else _length(spec.edges.from_)
    if nodes + edges > max_elements:
        raise MapTooLarge(
            f"graph map has {nodes} nodes and {edges} edges ({nodes + edges} in all); "
            f"the limit is {max_elements} (max_graph_elements)",
            {"kind": "graph", "nodes": nodes, "edges": edges, "max_graph_elements": max_elements},
        )


def _unpack(column: str, dtype: type, field: str) -> np.ndarray:
    """A base64 column as little-endian 8-byte values, decoded without the GIL."""
    raw = decode_base64(column)
    if raw is None:
        raise _error(f"'{field}' is not valid base64", field=field)
    if len(raw) % 8:
        raise _error(
            f"'{field}' decodes to {len(raw)} bytes, not a whole number of 8-byte values",
            field=field,
        )
    return raw.view(np.dtype(dtype).newbyteorder("<")).astype(dtype)


def _ids(column: Column, field: str) -> np.ndarray:
    if isinstance(column, str):
        return _unpack(column, np.int64, field)
    return id_array([] if column is None else column)


def _floats(column: Column, field: str) -> np.ndarray:
    if isinstance(column, str):
        return _unpack(column, np.float64, field)
    try:
        return np.array(column, dtype=np.float64).reshape(-1)  # None -> NaN
    except OverflowError:
        raise _error(f"'{field}' holds a number beyond float range", field=field) from None


def _positions(columns: _Columns, ids: np.ndarray) -> np.ndarray:
    """n x 2 positions, or all NaN; all-or-none, so the A* heuristic stays admissible."""
    n = ids.size
    if columns.x is None and columns.y is None:
        return np.full((n, 2), np.nan)
    if columns.x is None or columns.y is None:
        raise _error("nodes have an 'x' column without a 'y' column or the reverse")
    x, y = _floats(columns.x, "nodes.x"), _floats(columns.y, "nodes.y")
    if x.size != n or y.size != n:
        raise _error(
            f"{n} node ids but {x.size} x and {y.size} y values", nodes=n, x=x.size, y=y.size
        )
    xy = np.stack([x, y], axis=1)
    given = ~np.isnan(xy)
    if given.all():
        if not np.isfinite(xy).all():
            bad = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
            raise _error(
                f"node {_quote(ids[bad])} has a non-finite position", node=_quote(ids[bad])
            )
        return xy
    if not given.any():
        return xy
    half = np.flatnonzero(given[:, 0] != given[:, 1])
    if half.size:
        node = ids[int(half[0])]
        raise _error(f"node {_quote(node)} has only one of x and y", node=_quote(node))
    missing = ids[int(np.flatnonzero(~given[:, 0])[0])]
    raise _error(
        f"some nodes have x/y and others do not (node {_quote(missing)} has none); "
        "give positions for all nodes or for none",
        node=_quote(missing),
    )


def _endpoints(index: NodeIndex, columns: _Columns) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    src_ids, dst_ids = _ids(columns.src, "edges.from"), _ids(columns.dst, "edges.to")
    cost = _floats(columns.cost, "edges.cost")
    m = src_ids.size
    if dst_ids.size != m or cost.size != m:
        raise _error(
            f"{m} edge 'from' values but {dst_ids.size} 'to' and {cost.size} 'cost' values",
            edges=m,
        )
    bad_cost = np.flatnonzero(~(np.isfinite(cost) & (cost >= 0)))
    if bad_cost.size:
        e = int(bad_cost[0])
        raise _error(
            f"edge {e} has cost {float(cost[e])!r}; costs must be finite and >= 0",
            edge=e,
            cost=repr(float(cost[e])),
        )
    src, dst = index.lookup(src_ids), index.lookup(dst_ids)
    unknown = np.flatnonzero((src < 0) | (dst < 0))
    if unknown.size:
        e = int(unknown[0])
        node = src_ids[e] if src[e] < 0 else dst_ids[e]
        raise _error(
            f"edge {e} ({_quote(src_ids[e])} -> {_quote(dst_ids[e])}) names unknown node "
            f"{_quote(node)} ({unknown.size} such edges)",
            edge=e,
            node=_quote(node),
            unknown_edges=int(unknown.size),
        )
    return src, dst, cost


def decode_graph(spec: GraphMap, *, max_elements: int) -> Graph:
    _check_size(spec, max_elements)
    columns = _columns(spec)
    ids = _ids(columns.ids, "nodes.id")
    if ids.size == 0:
        raise _error("a graph needs at least one node")
    index = NodeIndex.build(ids)
    duplicates = index.duplicates()
    if duplicates:
        quoted = [_quote(node) for node in duplicates]
        raise _error(f"duplicate node ids [{', '.join(quoted)}]", duplicates=quoted)
    xy = _positions(columns, ids)
    src, dst, cost = _endpoints(index, columns)
    return Graph.from_arrays(index, xy, src, dst, cost, directed=spec.directed)
