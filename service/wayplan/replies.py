"""A plan result as JSON bytes, and a bound on their size known before they exist.

The small fields go through pydantic; the path is spliced in from the compiled row
writer (or base64) and the field from its base64 text, so no pose ever becomes a
Python object. Every transport encodes through here (via
:mod:`wayplan.transports.codec`), and the engine refuses a result whose bound is over
``max_reply_bytes`` before any of it is written.
"""

from __future__ import annotations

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


def _nav_values(path: NavPath) -> np.ndarray:
    poses = path.poses_array
    qz, qw = planar_quaternion(poses[:, 2])
    return np.column_stack([poses[:, 0], poses[:, 1], qz, qw])


Piece = bytes | wire.Part


def _pieces(path: PathModel | NavPath) -> list[Piece]:
    """The path object's JSON in pieces: text, and Parts for what is map-sized."""
    if isinstance(path, NavPath):
        return [
            b'{"header":',
            path.header.model_dump_json().encode(),
            b',"poses":',
            wire.json_rows_part(_nav_values(path), wire.NAV_POSE_ROW),
            b"}",
        ]
    cells, poses = path.cells_array, path.poses_array
    if path.encoding == "base64":
        cells_part = wire.b64_part(cells, "<i4")
        poses_part = wire.b64_part(poses, "<f8")
    else:
        cells_part = wire.json_rows_part(cells, wire.CELL_ROW)
        poses_part = wire.json_rows_part(poses, wire.POSE_ROW)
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
        return wire.json_rows_part(nodes.array, wire.ID_ROW)
    return wire.json_text(nodes)


def _bound(pieces: list[Piece]) -> int:
    return sum(p.bound if isinstance(p, wire.Part) else len(p) for p in pieces)


def _commands_pieces(commands: CommandSequence | None) -> list[Piece]:
    """The commands object's JSON in pieces: the small fields from pydantic, the
    commands and the trajectory from the row writer."""
    if commands is None:
        return [b"null"]
    head = commands.model_dump_json(exclude={"commands", "trajectory"}).encode()
    return [
        head[:-1],
        b',"commands":',
        wire.json_rows_part(commands.commands_array, wire.COMMAND_ROW),
        b',"trajectory":',
        wire.json_rows_part(commands.trajectory_array, wire.TIMED_POSE_ROW),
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
    pos = 0
    for piece in pieces:
        if isinstance(piece, wire.Part):
            pos += piece.write(out[pos:])
        else:
            out[pos : pos + len(piece)] = np.frombuffer(piece, dtype=np.uint8)
            pos += len(piece)
    return memoryview(out[:pos])
