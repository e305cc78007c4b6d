"""A large graph's row lists, read from the request body before pydantic sees it.

``lift_graph_rows`` finds ``map.nodes`` and ``map.edges`` in the raw JSON, reads their
rows into numpy columns with the compiled kernels of ``kernels/jsonscan.py`` (no GIL,
no Python object per row), and returns the body with both lists replaced by ``[]``,
for pydantic to validate everything else as usual. ``restore`` then puts the columns
in the validated map, in the columnar form ``decode_graph`` reads either way.

It returns None, and the body takes the general path unchanged, whenever the kernels
cannot read the rows exactly as that path would: string ids, escapes, unknown keys,
numbers not exact by one IEEE operation, malformed text. Errors therefore always come
from the general path, word for word.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wayplan.kernels.jsonscan import (
    FALL_BACK,
    count_rows_bound,
    graph_row_spans,
    read_rows,
)
from wayplan.models import GraphEdgeColumns, GraphMap, GraphNodeColumns

# Below this the general path is fast enough, and the lift costs more than it saves.
MIN_BODY_BYTES = 64 * 1024
# The fewest bytes a row can take ({"id":0} and {"from":0,"to":0,"cost":0}): with
# the brace count, this bounds the columns allocated at 3 bytes per body byte.
_MIN_NODE_ROW, _MIN_EDGE_ROW = 8, 26


def _keys(*names: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Key names as the kernels take them: a zero-padded byte matrix and the lengths."""
    lengths = np.array([len(name) for name in names], dtype=np.int64)
    matrix = np.zeros((len(names), int(lengths.max())), dtype=np.uint8)
    for k, name in enumerate(names):
        matrix[k, : len(name)] = np.frombuffer(name, dtype=np.uint8)
    return matrix, lengths


@dataclass(frozen=True, slots=True)
class _RowLayout:
    """How one list's rows map to columns: which keys are integers, which optional."""

    keys: tuple[np.ndarray, np.ndarray]  # names, lengths
    integral: np.ndarray
    optional: np.ndarray
    slot: np.ndarray  # key -> its row in the int or the float block
    int_columns: int
    float_columns: int
    min_row_bytes: int

    @classmethod
    def of(cls, names: tuple[bytes, ...], integral: list[bool], optional: list[bool], row: int):
        """``names``: the row's keys, the wire names of GraphNode or GraphEdge."""
        integral_keys = np.array(integral)
        slot = np.zeros(len(names), dtype=np.int64)
        slot[integral_keys] = np.arange(integral_keys.sum())
        slot[~integral_keys] = np.arange((~integral_keys).sum())
        return cls(
            _keys(*names),
            integral_keys,
            np.array(optional),
            slot,
            int(integral_keys.sum()),
            int((~integral_keys).sum()),
            row,
        )

    def read(self, buf: np.ndarray, start: int, stop: int) -> tuple[np.ndarray, np.ndarray] | None:
        capacity = min(count_rows_bound(buf, start, stop), (stop - start) // self.min_row_bytes)
        ints = np.empty((self.int_columns, capacity), dtype=np.int64)
        floats = np.empty((self.float_columns, capacity), dtype=np.float64)
        # Numbers left for numpy to convert: a member ("x":1e23,) takes 8 bytes at least.
        deferred = (stop - start) // 8 if self.float_columns else 0
        pending_text = np.empty((deferred, _NUMBER_TEXT), dtype=np.uint8)
        pending_at = np.empty((deferred, 2), dtype=np.int64)
        pending = np.zeros(1, dtype=np.int64)
        layout = (*self.keys, self.integral, self.optional, self.slot)
        rows = read_rows(buf, start, stop, *layout, ints, floats, pending_text, pending_at, pending)
        if rows == FALL_BACK:
            return None
        if pending[0] and not _convert(floats, pending_text, pending_at, int(pending[0])):
            return None
        return ints[:, :rows], floats[:, :rows]


# The longest number text kept for numpy (with its NUL); a longer one falls back.
_NUMBER_TEXT = 32


def _convert(floats: np.ndarray, text: np.ndarray, at: np.ndarray, count: int) -> bool:
    """The deferred numbers, converted by numpy from their text (correctly rounded, in
    C: no Python float per number), into their places; False if one is not finite
    (the general path refuses it)."""
    try:
        values = text[:count].view(f"S{_NUMBER_TEXT}").ravel().astype(np.float64)
    except (ValueError, OverflowError):
        return False
    if not np.isfinite(values).all():
        return False
    floats[at[:count, 0], at[:count, 1]] = values
    return True


# GraphNode: an integer id, optional x and y. GraphEdge: integer ends, a cost >= 0.
_NODES = _RowLayout.of(
    (b"id", b"x", b"y"), [True, False, False], [False, True, True], _MIN_NODE_ROW
)
_EDGES = _RowLayout.of(
    (b"from", b"to", b"cost"), [True, True, False], [False, False, False], _MIN_EDGE_ROW
)
_MAP = _keys(b"map")
_LISTS = _keys(b"nodes", b"edges", b"kind")
_GRAPH_KIND = _keys(b'"graph"')[0]  # the kind's raw value, quotes included


@dataclass(frozen=True, slots=True)
class LiftedRows:
    """A graph's rows as columns, taken out of a request body."""

    nodes: GraphNodeColumns
    edges: GraphEdgeColumns

    def restore(self, request: object) -> None:
        """Put the columns into the validated request's map (its lists left empty)."""
        spec = getattr(request, "map", None)
        if isinstance(spec, GraphMap) and spec.nodes == [] and spec.edges == []:
            spec.nodes, spec.edges = self.nodes, self.edges


def lift_graph_rows(
    body: bytes | bytearray | memoryview, min_bytes: int = MIN_BODY_BYTES
) -> tuple[bytes, LiftedRows] | None:
    """``(the body with map.nodes and map.edges emptied, their columns)``, or None."""
    if len(body) < min_bytes:
        return None
    buf = np.frombuffer(body, dtype=np.uint8)
    spans = np.empty(4, dtype=np.int64)
    if not graph_row_spans(buf, *_MAP, *_LISTS, _GRAPH_KIND, spans):
        return None
    node_start, node_stop, edge_start, edge_stop = (int(v) for v in spans[:4])
    nodes = _NODES.read(buf, node_start, node_stop)
    edges = _EDGES.read(buf, edge_start, edge_stop) if nodes is not None else None
    if nodes is None or edges is None:
        return None
    (ids,), (x, y) = nodes
    (src, dst), (cost,) = edges
    positioned = not np.isnan(x).all() or not np.isnan(y).all()
    columns = LiftedRows(
        GraphNodeColumns.model_construct(
            id=ids, x=x if positioned else None, y=y if positioned else None
        ),
        GraphEdgeColumns.model_construct(from_=src, to=dst, cost=cost),
    )
    first, second = sorted([(node_start, node_stop), (edge_start, edge_stop)])
    raw = memoryview(body).cast("B")  # slices of a view: the join is the one copy
    slim = b"".join([raw[: first[0]], b"[]", raw[first[1] : second[0]], b"[]", raw[second[1] :]])
    return slim, columns


def warm() -> None:
    """Compile (or load from the numba cache) the scanner on a tiny body."""
    body = b'{"map":{"nodes":[{"id":0,"x":0.5,"y":null}],"edges":[{"from":0,"to":0,"cost":1}]}}'
    assert lift_graph_rows(body, min_bytes=0) is not None
