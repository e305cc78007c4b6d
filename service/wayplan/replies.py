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

# Bytes of the path object's keys and punctuation, and of a result's "path"/"field" keys.
_FIXED = 256


def _nav_values(path: NavPath) -> np.ndarray:
    poses = path.poses_array
    qz, qw = planar_quaternion(poses[:, 2])
    return np.column_stack([poses[:, 0], poses[:, 1], qz, qw])


def _pieces(path: PathModel | NavPath, *, measure: bool) -> list[bytes] | int:
    """The path object's JSON in pieces, or (``measure``) a bound on its length."""
    if isinstance(path, NavPath):
        header = path.header.model_dump_json().encode()
        values = _nav_values(path)
        if measure:
            return _FIXED + len(header) + wire.json_rows_bound(values, wire.NAV_POSE_ROW)
        return [
            b'{"header":',
            header,
            b',"poses":',
            wire.json_rows(values, wire.NAV_POSE_ROW),
            b"}",
        ]
    nodes = _nodes_text(path.nodes, measure=measure)
    cells, poses = path.cells_array, path.poses_array
    if path.encoding == "base64":
        if measure:
            assert isinstance(nodes, int)
            return (
                _FIXED + nodes + wire.b64_size(cells.size, "<i4") + wire.b64_size(poses.size, "<f8")
            )
        cells_text = b'"' + wire.b64_array(cells, "<i4").encode() + b'"'
        poses_text = b'"' + wire.b64_array(poses, "<f8").encode() + b'"'
    else:
        if measure:
            assert isinstance(nodes, int)
            return (
                _FIXED
                + nodes
                + wire.json_rows_bound(cells, wire.CELL_ROW)
                + wire.json_rows_bound(poses, wire.POSE_ROW)
            )
        cells_text = wire.json_rows(cells, wire.CELL_ROW)
        poses_text = wire.json_rows(poses, wire.POSE_ROW)
    return [
        b'{"encoding":"',
        path.encoding.encode(),
        b'","cells":',
        cells_text,
        b',"poses":',
        poses_text,
        b',"nodes":',
        nodes,
        b"}",
    ]


def _nodes_text(nodes: Any, *, measure: bool) -> bytes | memoryview | int:
    """A graph path's node ids as JSON, or (``measure``) a bound on its length: int ids
    (an array) through the row writer, others (strings) through ``json``."""
    if isinstance(nodes, wire.Rows):
        if measure:
            return wire.json_rows_bound(nodes.array, wire.ID_ROW)
        return wire.json_rows(nodes.array, wire.ID_ROW)
    text = wire.json_text(nodes)
    return len(text) if measure else text


def _head(result: PlanResult) -> bytes:
    return result.model_dump_json(exclude={"path", "field", "commands"}).encode()


def _commands_pieces(commands: CommandSequence | None, *, measure: bool) -> list[bytes] | int:
    """The commands object's JSON in pieces (rows from the compiled writer), or
    (``measure``) a bound on its length."""
    if commands is None:
        return 4 if measure else [b"null"]
    head = commands.model_dump_json(exclude={"commands", "trajectory"}).encode()
    rows, poses = commands.commands_array, commands.trajectory_array
    if measure:
        return (
            _FIXED
            + len(head)
            + wire.json_rows_bound(rows, wire.COMMAND_ROW)
            + wire.json_rows_bound(poses, wire.TIMED_POSE_ROW)
        )
    return [
        head[:-1],
        b',"commands":',
        wire.json_rows(rows, wire.COMMAND_ROW),
        b',"trajectory":',
        wire.json_rows(poses, wire.TIMED_POSE_ROW),
        b"}",
    ]


def _field_json(field: DistanceField | None) -> bytes:
    return b"null" if field is None else field.model_dump_json().encode()


def size_bound(result: PlanResult, field_samples: int = 0) -> int:
    """At least ``len(encode(result))`` once a field of ``field_samples`` values (if
    any) is added; within a few percent of it for long paths."""
    path = _pieces(result.path, measure=True)
    assert isinstance(path, int)
    field = _FIXED + wire.b64_size(field_samples, "<f4") if field_samples else 0
    commands = _commands_pieces(result.commands, measure=True)
    assert isinstance(commands, int)
    return len(_head(result)) + path + field + commands + _FIXED


def encode(result: PlanResult) -> bytes:
    """``result`` as its JSON reply."""
    path = _pieces(result.path, measure=False)
    assert isinstance(path, list)
    commands = _commands_pieces(result.commands, measure=False)
    assert isinstance(commands, list)
    head = _head(result)
    return b"".join(
        [
            head[:-1],
            b',"path":',
            *path,
            b',"field":',
            _field_json(result.field),
            b',"commands":',
            *commands,
            b"}",
        ]
    )
