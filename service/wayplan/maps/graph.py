"""Explicit graph specs -> Graph (CSR), with every id and position checked."""

from __future__ import annotations

from collections import Counter
from collections.abc import Hashable

import numpy as np

from wayplan.errors import InvalidMap, MapTooLarge
from wayplan.graph import Graph
from wayplan.models import GraphMap, GraphNode


def _error(message: str, **details: object) -> InvalidMap:
    return InvalidMap(f"graph map: {message}", {"kind": "graph", **details})


def _check_size(spec: GraphMap, max_cells: int) -> None:
    """Nodes plus edges count against the same limit as a grid's cells: memory is alike."""
    size = len(spec.nodes) + len(spec.edges)
    if size > max_cells:
        raise MapTooLarge(
            f"graph map has {len(spec.nodes)} nodes and {len(spec.edges)} edges ({size} in all); "
            f"the limit is {max_cells}",
            {
                "kind": "graph",
                "nodes": len(spec.nodes),
                "edges": len(spec.edges),
                "max_cells": max_cells,
            },
        )


def _index(nodes: list[GraphNode]) -> dict[Hashable, int]:
    index = {node.id: i for i, node in enumerate(nodes)}
    if len(index) != len(nodes):
        duplicates = [node_id for node_id, n in Counter(n.id for n in nodes).items() if n > 1]
        raise _error(f"duplicate node ids {duplicates[:10]!r}", duplicates=duplicates[:10])
    return index


def _positions(nodes: list[GraphNode]) -> np.ndarray:
    """n x 2 positions, or all NaN; positions are all-or-none so heuristics stay admissible."""
    half = [node.id for node in nodes if (node.x is None) != (node.y is None)]
    if half:
        raise _error(f"node {half[0]!r} has only one of x and y", node=half[0])
    placed = [node.x is not None for node in nodes]
    if all(placed):
        return np.array([[node.x, node.y] for node in nodes], dtype=np.float64)
    if any(placed):
        missing = nodes[placed.index(False)].id
        raise _error(
            f"some nodes have x/y and others do not (node {missing!r} has none); "
            "give positions for all nodes or for none",
            node=missing,
        )
    return np.full((len(nodes), 2), np.nan)


def decode_graph(spec: GraphMap, *, max_cells: int) -> Graph:
    _check_size(spec, max_cells)
    index = _index(spec.nodes)
    xy = _positions(spec.nodes)
    edges: list[tuple[int, int, float]] = []
    for number, edge in enumerate(spec.edges):
        src, dst = index.get(edge.from_), index.get(edge.to)
        if src is None or dst is None:
            unknown = edge.from_ if src is None else edge.to
            raise _error(
                f"edge {number} ({edge.from_!r} -> {edge.to!r}) names unknown node {unknown!r}",
                edge=number,
                node=unknown,
            )
        edges.append((src, dst, edge.cost))
    return Graph.from_edges([node.id for node in spec.nodes], xy, edges, directed=spec.directed)
