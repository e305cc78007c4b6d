"""graph kind -> CSR Graph: neighbours, weights, direction, ids and positions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import TypeAdapter
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from wayplan.graph import Graph
from wayplan.maps import decode_map
from wayplan.models import MapSpec

SPEC = TypeAdapter(MapSpec)

# The lecture example: six nodes on a unit grid, orthogonal edges cost 1, diagonals 1.4.
#   C - D - G        y = 1
#   | / |            (S-A-B on y = 0)
#   S - A - B
LECTURE = {
    "kind": "graph",
    "nodes": [
        {"id": "S", "x": 0, "y": 0},
        {"id": "A", "x": 1, "y": 0},
        {"id": "B", "x": 2, "y": 0},
        {"id": "C", "x": 0, "y": 1},
        {"id": "D", "x": 1, "y": 1},
        {"id": "G", "x": 2, "y": 1},
    ],
    "edges": [
        {"from": "S", "to": "A", "cost": 1},
        {"from": "A", "to": "B", "cost": 1},
        {"from": "S", "to": "C", "cost": 1},
        {"from": "C", "to": "D", "cost": 1},
        {"from": "D", "to": "G", "cost": 1},
        {"from": "A", "to": "D", "cost": 1},
        {"from": "S", "to": "D", "cost": 1.4},
    ],
}


def decode(spec: dict) -> Graph:
    graph = decode_map(SPEC.validate_python(spec), max_cells=1000)
    assert isinstance(graph, Graph)
    return graph


def neighbours(graph: Graph) -> dict[object, dict[object, float]]:
    """Adjacency read back out of the CSR arrays."""
    out: dict[object, dict[object, float]] = {}
    for i, node_id in enumerate(graph.ids):
        lo, hi = graph.indptr[i], graph.indptr[i + 1]
        out[node_id] = {
            graph.ids[j]: float(w)
            for j, w in zip(graph.indices[lo:hi], graph.weights[lo:hi], strict=True)
        }
    return out


def reference_neighbours(spec: dict, directed: bool) -> dict[object, dict[object, float]]:
    out: dict[object, dict[object, float]] = {node["id"]: {} for node in spec["nodes"]}
    for edge in spec["edges"]:
        out[edge["from"]][edge["to"]] = float(edge["cost"])
        if not directed:
            out[edge["to"]][edge["from"]] = float(edge["cost"])
    return out


@pytest.mark.parametrize("directed", [False, True])
def test_csr_matches_the_edge_list(directed: bool) -> None:
    spec = {**LECTURE, "directed": directed}
    graph = decode(spec)
    assert graph.directed is directed
    assert graph.ids == ("S", "A", "B", "C", "D", "G")
    assert len(graph.indptr) == graph.nodes + 1 and graph.indptr[0] == 0
    assert graph.indptr[-1] == len(graph.indices) == len(spec["edges"]) * (1 if directed else 2)
    assert neighbours(graph) == reference_neighbours(spec, directed)


def test_lecture_example_shortest_costs() -> None:
    graph = decode(LECTURE)
    matrix = csr_matrix(
        (graph.weights, graph.indices, graph.indptr), shape=(graph.nodes, graph.nodes)
    )
    dist = dijkstra(matrix, indices=graph.index_of("S"))
    costs = dict(zip(graph.ids, dist.tolist(), strict=True))
    assert costs == pytest.approx({"S": 0, "A": 1, "B": 2, "C": 1, "D": 1.4, "G": 2.4})
    assert graph.has_positions
    np.testing.assert_array_equal(graph.xy[graph.index_of("G")], [2.0, 1.0])


def test_directed_edges_go_one_way() -> None:
    graph = decode({**LECTURE, "directed": True})
    assert "S" not in neighbours(graph)["A"] and neighbours(graph)["S"]["A"] == 1.0


def test_int_and_str_ids_without_positions() -> None:
    graph = decode(
        {
            "kind": "graph",
            "nodes": [{"id": 1}, {"id": "1"}, {"id": 2}],
            "edges": [{"from": 1, "to": "1", "cost": 0.5}, {"from": "1", "to": 2, "cost": 2}],
        }
    )
    assert graph.ids == (1, "1", 2)
    assert graph.index_of("1") == 1 and graph.index_of(1) == 0
    assert not graph.has_positions and np.isnan(graph.xy).all()
    assert neighbours(graph) == {1: {"1": 0.5}, "1": {1: 0.5, 2: 2.0}, 2: {"1": 2.0}}


def test_graph_without_edges() -> None:
    graph = decode({"kind": "graph", "nodes": [{"id": "a"}, {"id": "b"}], "edges": []})
    assert graph.indptr.tolist() == [0, 0, 0] and graph.indices.size == 0


def test_heuristic_positions_are_kept_exactly() -> None:
    graph = decode(LECTURE)
    d = graph.xy[graph.index_of("G")] - graph.xy[graph.index_of("S")]
    assert math.hypot(*d) == pytest.approx(math.sqrt(5))
