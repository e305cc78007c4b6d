"""Explicit graphs: nodes with optional positions and weighted edges, in CSR form."""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True)
class Graph:
    """Immutable weighted graph. Node ``i`` has outgoing edges
    ``indices[indptr[i]:indptr[i+1]]`` with costs ``weights[...]``."""

    ids: tuple[Hashable, ...]
    indptr: np.ndarray  # int64, n + 1
    indices: np.ndarray  # int64, m
    weights: np.ndarray  # float64, m
    xy: np.ndarray  # float64, n x 2; NaN where a node has no position
    directed: bool
    index: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not self.index:
            self.index.update({node_id: i for i, node_id in enumerate(self.ids)})

    @property
    def nodes(self) -> int:
        return len(self.ids)

    @property
    def has_positions(self) -> bool:
        return bool(self.nodes) and not np.isnan(self.xy).any()

    def index_of(self, node_id: Hashable) -> int | None:
        return self.index.get(node_id)

    @classmethod
    def from_edges(
        cls,
        ids: Sequence[Hashable],
        xy: np.ndarray,
        edges: Sequence[tuple[int, int, float]],
        *,
        directed: bool,
    ) -> Graph:
        """Build from edges given as (from_index, to_index, cost)."""
        n = len(ids)
        src = np.array([e[0] for e in edges], dtype=np.int64)
        dst = np.array([e[1] for e in edges], dtype=np.int64)
        cost = np.array([e[2] for e in edges], dtype=np.float64)
        if not directed:
            src, dst = np.concatenate([src, dst]), np.concatenate([dst, src])
            cost = np.concatenate([cost, cost])
        order = np.argsort(src, kind="stable")
        src, dst, cost = src[order], dst[order], cost[order]
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
        return cls(tuple(ids), indptr, dst, cost, np.asarray(xy, dtype=np.float64), directed)
