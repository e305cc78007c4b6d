"""A plan result as JSON bytes, and a bound on their size known before they exist.

The small fields go through pydantic; the path is spliced in from the compiled row
writer (or base64) and the field from its base64 text, so no pose ever becomes a
Python object. Every transport encodes through here (via
:mod:`wayplan.transports.codec`), and the engine refuses a result whose bound is over
``max_reply_bytes`` before any of it is written.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from wayplan import wire
from wayplan.models import (
    CommandSequence,
    DistanceField,
    NavPath,
    PathModel,
    PlanResult,
    planar_quaternion,
)

# Bytes of the path object's keys and punctuation, and of a result's "path", "field"
# and "commands" keys.
_FIXED = 256


def _nav_values(poses: np.ndarray) -> np.ndarray:
    qz, qw = planar_quaternion(poses[:, 2])
    return np.column_stack([poses[:, 0], poses[:, 1], qz, qw])


def _rows_part(rows: Any, row: wire.RowTemplate, values: Any = None) -> Piece:
    """The rows' JSON Part, made once per path (rows other than wire.Rows: each time)."""
    if isinstance(rows, wire.Rows):
        return rows.json_part(row, values)
    array = np.asarray(rows)
    return wire.json_rows_part(array if values is None else values(array), row)


Piece = bytes | wire.Part


def _pieces(path: PathModel | NavPath) -> list[Piece]:
    """The path object's JSON in pieces: text, and Parts for what is map-sized."""
    if isinstance(path, NavPath):
        return [
            b'{"header":',
            path.header.model_dump_json().encode(),
            b',"poses":',
            _rows_part(path.poses, wire.NAV_POSE_ROW, _nav_values),
            b"}",
        ]
    cells, poses = path.cells_array, path.poses_array
    if path.encoding == "base64":
        cells_part = wire.b64_part(cells, "<i4")
        poses_part = wire.b64_part(poses, "<f8")
    else:
        cells_part = _rows_part(path.cells, wire.CELL_ROW)
        poses_part = _rows_part(path.poses, wire.POSE_ROW)
    return [
        b'{"encoding":"',
        path.encoding.encode(),
        b'","cells":',
        cells_part,
        b',"poses":',
        poses_part,
        b',"nodes":',
        _nodes_piece(path.nodes),
        b"}",
    ]


def _nodes_piece(nodes: Any) -> Piece:
    """A graph path's node ids as JSON: int ids (an array) through the row writer,
    others (strings) through ``json``."""
    if isinstance(nodes, wire.Rows):
        return _rows_part(nodes, wire.ID_ROW)
    return wire.json_text(nodes)


def _bound(pieces: list[Piece]) -> int:
    return sum(_size(p) for p in pieces)


def _commands_pieces(commands: CommandSequence | None) -> list[Piece]:
    """The commands object's JSON in pieces: the small fields from pydantic, the
    commands and the trajectory from the row writer."""
    if commands is None:
        return [b"null"]
    head = commands.model_dump_json(exclude={"commands", "trajectory"}).encode()
    return [
        head[:-1],
        b',"commands":',
        _rows_part(commands.commands, wire.COMMAND_ROW),
        b',"trajectory":',
        _rows_part(commands.trajectory, wire.TIMED_POSE_ROW),
        b"}",
    ]


def _head(result: PlanResult) -> bytes:
    return result.model_dump_json(exclude={"path", "field", "commands"}).encode()


def _field_json(field: DistanceField | None) -> bytes:
    return b"null" if field is None else field.model_dump_json().encode()


def size_bound(result: PlanResult, field_samples: int = 0) -> int:
    """At least ``len(encode(result))`` once a field of ``field_samples`` values (if
    any) is added; within a few percent of it for long paths."""
    field = _FIXED + wire.b64_size(field_samples, "<f4") if field_samples else 0
    commands = _FIXED + _bound(_commands_pieces(result.commands))
    return len(_head(result)) + _FIXED + _bound(_pieces(result.path)) + field + commands


def encode(result: PlanResult) -> bytes:
    """``result`` as its JSON reply."""
    return encode_view(result).tobytes()


def encode_view(result: PlanResult) -> memoryview:
    """``result`` as its JSON reply, written into one buffer (each map-sized part once,
    in place) and handed out as it is: a transport that takes any bytes-like body
    saves a copy of a reply that can be tens of MB."""
    head = _head(result)
    pieces = [head[:-1], b',"path":', *_pieces(result.path)]
    pieces += [b',"field":', _field_json(result.field)]
    pieces += [b',"commands":', *_commands_pieces(result.commands), b"}"]
    out = np.empty(_bound(pieces), dtype=np.uint8)
    if out.size < _SIDE_BY_SIDE_BYTES:
        return memoryview(out[: _write_in_order(pieces, out)])
    return memoryview(out[: _write_side_by_side(pieces, out)])


# A reply this long is written by two threads (the kernels run without the GIL): on
# a 250k-pose path that is about half of the 24 ms its JSON takes on one core.
_SIDE_BY_SIDE_BYTES = 1 << 20
_helper: ThreadPoolExecutor | None = None
_helper_lock = threading.Lock()


def _write_in_order(pieces: list[Piece], out: np.ndarray) -> int:
    pos = 0
    for piece in pieces:
        if isinstance(piece, wire.Part):
            pos += piece.write(out[pos:])
        else:
            out[pos : pos + len(piece)] = np.frombuffer(piece, dtype=np.uint8)
            pos += len(piece)
    return pos


def _write_side_by_side(pieces: list[Piece], out: np.ndarray) -> int:
    """Each map-sized part split in two, every piece written at the start of its
    bound's room (so none waits for the length of the one before), the parts shared
    between this thread and a helper; then the text is closed up, left to right."""
    split: list[Piece] = []
    for piece in pieces:
        split += piece.split(2) if isinstance(piece, wire.Part) else [piece]
    starts = np.cumsum([0] + [_size(p) for p in split[:-1]]).tolist()
    parts = sorted(
        (i for i, p in enumerate(split) if isinstance(p, wire.Part)),
        key=lambda i: -split[i].bound,
    )
    lanes: tuple[list[int], list[int]] = ([], [])
    load = [0, 0]
    for i in parts:  # the largest first, each to the lighter lane
        lane = int(load[1] < load[0])
        lanes[lane].append(i)
        load[lane] += split[i].bound
    written = [len(p) if isinstance(p, bytes) else 0 for p in split]

    def write(indices: list[int]) -> None:
        for i in indices:
            written[i] = split[i].write(out[starts[i] : starts[i] + split[i].bound])

    helper = _helper_pool().submit(write, lanes[1]) if lanes[1] else None
    write(lanes[0])
    if helper is not None:
        helper.result()
    pos = 0
    for i, piece in enumerate(split):
        if isinstance(piece, bytes):
            out[pos : pos + len(piece)] = np.frombuffer(piece, dtype=np.uint8)
        elif starts[i] != pos:
            out[pos : pos + written[i]] = out[starts[i] : starts[i] + written[i]]
        pos += written[i]
    return pos


def _size(piece: Piece) -> int:
    return piece.bound if isinstance(piece, wire.Part) else len(piece)


def _helper_pool() -> ThreadPoolExecutor:
    global _helper
    with _helper_lock:
        if _helper is None:
            _helper = ThreadPoolExecutor(2, thread_name_prefix="wayplan-reply")
        return _helper
