"""Explicit graphs: nodes with optional positions and weighted edges, in CSR form."""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from wayplan.kernels.csr import fill_csr, lookup_ids, sort_ids


@dataclass(frozen=True, slots=True)
class NodeIndex:
    """Node id -> node index, for every id at once. Integer ids (the common case, and
    the only kind a base64 column can carry) are looked up in a sorted int64 copy;
    string or mixed ids in a dict, filled and read by C loops."""

    ids: np.ndarray  # int64, or object for string / mixed ids
    order: np.ndarray | None  # int ids: argsort of ids
    sorted_ids: np.ndarray | None  # int ids: ids[order]
    table: dict[Hashable, int] | None  # other ids

    @classmethod
    def build(cls, ids: np.ndarray) -> NodeIndex:
        if ids.dtype == np.int64:
            return cls(ids, *sort_ids(ids), None)
        return cls(ids, None, None, dict(zip(ids.tolist(), range(ids.size), strict=True)))

    def duplicates(self, limit: int = 10) -> list[Hashable]:
        """Up to ``limit`` ids that occur more than once."""
        if self.sorted_ids is not None:
            twice = self.sorted_ids[1:][self.sorted_ids[1:] == self.sorted_ids[:-1]]
            return np.unique(twice)[:limit].tolist()
        assert self.table is not None
        if len(self.table) == self.ids.size:
            return []
        first = np.fromiter(self.table.values(), dtype=np.int64, count=len(self.table))
        later = np.ones(self.ids.size, dtype=bool)
        later[first] = False
        return list(dict.fromkeys(self.ids[later].tolist()))[:limit]

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """The index of each key (an int64 or object array), -1 where it is no node's id."""
        if self.sorted_ids is not None:
            assert self.order is not None
            known = np.ones(keys.size, dtype=bool)
            if keys.dtype != np.int64:  # some key is a string (or beyond int64): no node's id
                known = np.array([type(k) is int and _INT64_MIN <= k <= _INT64_MAX for k in keys])
                keys = np.where(known, keys, 0).astype(np.int64)
            found = np.empty(keys.size, dtype=np.int64)
            lookup_ids(self.sorted_ids, self.order, keys, found)
            return np.where(known, found, -1)
        assert self.table is not None
        found = map(self.table.get, keys.tolist(), [-1] * keys.size)
        return np.fromiter(found, dtype=np.int64, count=keys.size)


_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1


def id_array(values: Sequence[Hashable] | np.ndarray) -> np.ndarray:
    """Node ids as an int64 array when every id is a Python int in int64 range, else an
    object array (strings and ints stay distinct: 1 and "1" are different ids)."""
    if isinstance(values, np.ndarray) and values.dtype == np.int64:
        return values
    values = list(values)
    if set(map(type, values)) <= {int}:
        try:
            return np.array(values, dtype=np.int64).reshape(-1)
        except OverflowError:
            pass
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


@dataclass(frozen=True, slots=True)
class Graph:
    """Immutable weighted graph. Node ``i`` has outgoing edges
    ``indices[indptr[i]:indptr[i+1]]`` with costs ``weights[...]``; ``ids[i]`` is its
    wire id. An undirected graph stores each edge both ways."""

    indptr: np.ndarray  # int64, n + 1
    indices: np.ndarray  # int64, m
    weights: np.ndarray  # float64, m
    xy: np.ndarray  # float64, n x 2; NaN where a node has no position
    directed: bool
    index: NodeIndex

    @property
    def ids(self) -> tuple[Hashable, ...]:
        """Every node's wire id, in index order (made on request: a 200k-node graph's
        tuple of ints would hold the GIL for about 5 ms of every plan)."""
        return tuple(self.index.ids.tolist())

    @property
    def nodes(self) -> int:
        return int(self.index.ids.size)

    @property
    def has_positions(self) -> bool:
        return bool(self.nodes) and not np.isnan(self.xy).any()

    def index_of(self, node_id: Hashable) -> int | None:
        if isinstance(node_id, bool):
            return None
        found = int(self.index.lookup(id_array([node_id]))[0])
        return None if found < 0 else found

    def node_ids(self, indices: np.ndarray) -> list[Hashable]:
        """The wire ids of the nodes at ``indices``, as Python ints or strings."""
        return self.index.ids[np.asarray(indices, dtype=np.int64)].tolist()

    @classmethod
    def from_arrays(
        cls,
        index: NodeIndex,
        xy: np.ndarray,
        src: np.ndarray,
        dst: np.ndarray,
        cost: np.ndarray,
        *,
        directed: bool,
    ) -> Graph:
        """Build from checked edge arrays of node indices (src -> dst at cost)."""
        n = index.ids.size
        m = src.size * (1 if directed else 2)
        indptr = np.zeros(n + 1, dtype=np.int64)
        indices = np.empty(m, dtype=np.int64)
        weights = np.empty(m, dtype=np.float64)
        fill_csr(
            np.ascontiguousarray(src, dtype=np.int64),
            np.ascontiguousarray(dst, dtype=np.int64),
            np.ascontiguousarray(cost, dtype=np.float64),
            not directed,
            indptr,
            indices,
            weights,
        )
        return cls(
            indptr,
            indices,
            weights,
            np.ascontiguousarray(xy, dtype=np.float64).reshape(n, 2),
            directed,
            index,
        )

    @classmethod
    def from_edges(
        cls,
        ids: Sequence[Hashable],
        xy: np.ndarray,
        edges: Sequence[tuple[int, int, float]],
        *,
        directed: bool,
    ) -> Graph:
        """Build from edges given as (from_index, to_index, cost), for tests and warm-up."""
        table = np.array(edges, dtype=np.float64).reshape(-1, 3)
        return cls.from_arrays(
            NodeIndex.build(id_array(ids)),
            xy,
            table[:, 0].astype(np.int64),
            table[:, 1].astype(np.int64),
            table[:, 2],
            directed=directed,
        )
