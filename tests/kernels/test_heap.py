"""The search heap: pops come out in key order, and compaction keeps exactly the best
entry of every open node."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wayplan.kernels.config import CLOSED
from wayplan.kernels.heap import compact, pop, push, replace_top


def pop_all(hk: np.ndarray, hid: np.ndarray, size: int) -> list[tuple[float, int]]:
    out = []
    while size > 0:
        key = hk[0]
        node, size = pop(hk, hid, size)
        out.append((float(key), int(node)))
    return out


@settings(max_examples=200)
@given(
    keys=st.lists(
        st.floats(0, 1e6, allow_nan=False, allow_infinity=False).map(lambda k: round(k, 1)),
        max_size=300,
    )
)
def test_pops_come_out_in_key_order(keys: list[float]) -> None:
    hk = np.empty(len(keys) + 1)
    hid = np.empty(len(keys) + 1, dtype=np.int64)
    size = 0
    for node, key in enumerate(keys):
        size = push(hk, hid, size, key, node)
    assert size == len(keys)
    popped = pop_all(hk, hid, size)
    assert [k for k, _ in popped] == sorted(keys)
    assert sorted(node for _, node in popped) == list(range(len(keys)))
    # Each popped id carries its own key.
    assert all(keys[node] == key for key, node in popped)


def test_interleaved_pushes_and_pops() -> None:
    rng = np.random.default_rng(4)
    hk = np.empty(2000)
    hid = np.empty(2000, dtype=np.int64)
    size = 0
    shadow: list[tuple[float, int]] = []
    for step in range(3000):
        if shadow and rng.random() < 0.45:
            key = hk[0]
            node, size = pop(hk, hid, size)
            best = min(k for k, _ in shadow)
            assert key == best
            shadow.remove((float(key), int(node)))
        else:
            key = float(rng.integers(0, 50))  # many equal keys
            size = push(hk, hid, size, key, step)
            shadow.append((key, step))
        assert size == len(shadow)


@settings(max_examples=200)
@given(
    keys=st.lists(st.integers(0, 60).map(float), min_size=1, max_size=200),
    steps=st.lists(st.tuples(st.booleans(), st.integers(0, 60)), max_size=300),
)
def test_replace_top_is_a_pop_then_a_push(keys: list[float], steps) -> None:
    """The search swaps its held-back successor for the heap's top in one pass: the
    popped entry is the minimum and the heap afterwards holds the same entries as a
    pop then a push (many equal keys)."""
    hk = np.empty(len(keys) + len(steps) + 1)
    hid = np.empty(len(hk), dtype=np.int64)
    size = 0
    shadow: list[tuple[float, int]] = []
    for node, key in enumerate(keys):
        size = push(hk, hid, size, key, node)
        shadow.append((key, node))
    for step, (replace, extra) in enumerate(steps, start=len(keys)):
        top_key = float(hk[0])
        assert top_key == min(k for k, _ in shadow)
        if replace and size:
            new_key = top_key + extra  # never better than the top, as in the search
            node = replace_top(hk, hid, size, new_key, step)
            shadow.append((new_key, step))
        else:
            size = push(hk, hid, size, float(extra), step)
            shadow.append((float(extra), step))
            continue
        shadow.remove((top_key, int(node)))
    assert size == len(shadow)
    popped = pop_all(hk, hid, size)
    assert [k for k, _ in popped] == sorted(k for k, _ in shadow)
    assert sorted(popped) == sorted(shadow)


def test_compact_keeps_the_best_entry_of_each_open_node() -> None:
    cells = np.zeros(10, dtype=np.uint8)
    cells[[2, 5]] = CLOSED
    entries = [
        (7.0, 1),
        (3.0, 1),
        (9.0, 1),
        (1.0, 2),
        (4.0, 3),
        (4.0, 3),
        (0.5, 5),
        (6.0, 4),
        (2.0, 4),
        (8.0, 9),
    ]
    hk = np.empty(len(entries) + 4)
    hid = np.empty(len(entries) + 4, dtype=np.int64)
    size = 0
    for key, node in entries:
        size = push(hk, hid, size, key, node)
    kept = compact(hk, hid, size, cells)
    # Nodes 2 and 5 are closed; 1, 3, 4 and 9 keep their cheapest entry once.
    assert kept == 4
    assert pop_all(hk, hid, kept) == [(2.0, 4), (3.0, 1), (4.0, 3), (8.0, 9)]


@settings(max_examples=200)
@given(
    entries=st.lists(st.tuples(st.integers(0, 1000), st.integers(0, 30)), max_size=200),
    closed=st.sets(st.integers(0, 30)),
)
def test_compact_against_a_dictionary(entries, closed) -> None:
    cells = np.zeros(31, dtype=np.uint8)
    cells[list(closed)] = CLOSED
    hk = np.empty(len(entries) + 1)
    hid = np.empty(len(entries) + 1, dtype=np.int64)
    size = 0
    best: dict[int, float] = {}
    for key, node in entries:
        size = push(hk, hid, size, float(key), node)
        if node not in closed:
            best[node] = min(best.get(node, np.inf), float(key))
    kept = compact(hk, hid, size, cells)
    assert kept == len(best)
    popped = pop_all(hk, hid, kept)
    assert [k for k, _ in popped] == sorted(best.values())
    assert {node: key for key, node in popped} == best


@pytest.mark.parametrize("size", [0, 1, 2, 5, 17])
def test_compact_small_heaps(size: int) -> None:
    cells = np.zeros(size + 1, dtype=np.uint8)
    hk = np.empty(size + 1)
    hid = np.empty(size + 1, dtype=np.int64)
    n = 0
    for node in range(size):
        n = push(hk, hid, n, float(size - node), node)
    kept = compact(hk, hid, n, cells)
    assert kept == size
    assert [node for _, node in pop_all(hk, hid, kept)] == list(range(size))[::-1]
