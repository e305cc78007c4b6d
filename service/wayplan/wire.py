"""Map-sized parts of a result on the wire: path rows, base64 arrays and fields.

A result keeps its path as numpy arrays (:class:`Rows` shows them as a sequence of
models, built only when looked at). :func:`json_rows` writes rows as JSON text with
a compiled fixed-point writer, :func:`b64_array` as little-endian bytes; both have
an exact-enough size bound (:func:`json_rows_bound`, :func:`b64_size`) so a reply
can be refused before it is built.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from wayplan.kernels.b64 import ALPHABET, PAIRS16, b64_encode, encoded_size
from wayplan.kernels.jsonrows import column_extent, write_rows

# Poses are written at 1 µm (and 1 µrad): far below any map's resolution.
POSE_DECIMALS = 6
# Below this magnitude ``v * 1e6`` is an integer float64 holds exactly (< 2**53), so
# the text is ``v`` to the micrometre. Larger values (a map 1000 km from its origin)
# go through Python's float repr instead.
FIXED_POINT_LIMIT = 1e9


def on_pose_grid(poses: np.ndarray) -> np.ndarray:
    """``poses`` rounded to the JSON writer's 1 µm (1 µrad) grid, so a path reads back
    the same in-process, from JSON and from base64."""
    scale = 10.0**POSE_DECIMALS
    return np.rint(poses * scale) / scale


class Rows(Sequence):
    """A read-only sequence over the rows of an array; ``item`` makes each element on
    access, so a 250k-row path costs nothing until someone iterates it."""

    __slots__ = ("_parts", "array", "item")

    def __init__(self, array: np.ndarray, item: Callable[[np.ndarray], Any]) -> None:
        self.array = array
        self.item = item
        self._parts: dict[int, Part | bytes] = {}

    def json_part(
        self, row: RowTemplate, values: Callable[[np.ndarray], np.ndarray] | None = None
    ) -> Part | bytes:
        """:func:`json_rows_part` of the rows (or of ``values(array)``), made once per
        template: a reply's size bound and the reply itself share it."""
        part = self._parts.get(id(row))
        if part is None:
            part = json_rows_part(self.array if values is None else values(self.array), row)
            self._parts[id(row)] = part
        return part

    def __len__(self) -> int:
        return len(self.array)

    def __getitem__(self, index: Any) -> Any:
        if isinstance(index, slice):
            return [self.item(row) for row in self.array[index]]
        return self.item(self.array[index])

    def __iter__(self) -> Iterator[Any]:
        return (self.item(row) for row in self.array)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Rows):
            return self.array.shape == other.array.shape and bool(
                np.array_equal(self.array, other.array)
            )
        if isinstance(other, Sequence) and not isinstance(other, str):
            return list(self) == list(other)
        return NotImplemented

    def __repr__(self) -> str:
        return f"Rows({len(self)} x {self.array.shape[1] if self.array.ndim == 2 else 0})"


# ------------------------------------------------------------------ JSON rows


class RowTemplate:
    """The fixed text around each value of a row: ``pieces[0] v0 pieces[1] ... v(k-1)
    pieces[k]``, with ``decimals[j]`` digits for value j (0: an integer)."""

    def __init__(self, pieces: Sequence[str], decimals: Sequence[int]) -> None:
        assert len(pieces) == len(decimals) + 1
        encoded = [p.encode() for p in pieces]
        self.pieces = tuple(pieces)
        self.template = np.frombuffer(b"".join(encoded), dtype=np.uint8).copy()
        self.offsets = np.cumsum([0, *map(len, encoded)]).astype(np.int64)
        self.decimals = np.asarray(decimals, dtype=np.int64)
        self.scales = 10**self.decimals
        self.fixed_bytes = int(self.offsets[-1])


POSE_ROW = RowTemplate(('{"x":', ',"y":', ',"yaw":', "}"), (POSE_DECIMALS,) * 3)
CELL_ROW = RowTemplate(("[", ",", "]"), (0, 0))
# A plan's commands: [t, linear.x, angular.z] as TimedTwist, and its trajectory.
COMMAND_ROW = RowTemplate(
    ('{"t":', ',"linear":{"x":', '},"angular":{"z":', "}}"), (POSE_DECIMALS,) * 3
)
TIMED_POSE_ROW = RowTemplate(('{"t":', ',"x":', ',"y":', ',"yaw":', "}"), (POSE_DECIMALS,) * 4)
# A bare integer per row: ``[3,7,...]`` (a graph path's node ids).
ID_ROW = RowTemplate(("", ""), (0,))
# geometry_msgs/PoseStamped without its own header (nav_msgs/Path's header covers it);
# the values are x, y, and the quaternion's z and w (planar: x = y = 0).
NAV_POSE_ROW = RowTemplate(
    (
        '{"pose":{"position":{"x":',
        ',"y":',
        ',"z":0.0},"orientation":{"x":0.0,"y":0.0,"z":',
        ',"w":',
        "}}}",
    ),
    (POSE_DECIMALS,) * 4,
)


def _value_bytes(max_abs: float, decimals: int) -> int:
    """Most bytes a value of magnitude <= ``max_abs`` takes: sign, digits, dot, decimals."""
    whole_digits = len(str(int(max_abs))) if max_abs >= 1 else 1
    return 1 + whole_digits + (1 + decimals if decimals else 0)


def _extent(values: np.ndarray, row: RowTemplate) -> tuple[np.ndarray, np.ndarray] | None:
    """The values as a contiguous (n, k) float64 array and their per-column magnitude,
    or None when fixed point cannot hold them (non-finite, or too large)."""
    values = np.ascontiguousarray(values, dtype=np.float64).reshape(-1, len(row.decimals))
    extent, finite = column_extent(values)
    if not finite or (extent.size and float(extent.max()) >= FIXED_POINT_LIMIT):
        return None
    return values, extent


def _row_bound(extent: np.ndarray, row: RowTemplate) -> int:
    return (
        row.fixed_bytes
        + 1
        + sum(_value_bytes(float(m), int(d)) for m, d in zip(extent, row.decimals, strict=True))
    )


class Part:
    """A map-sized piece of a reply, written straight into the reply's one buffer:
    ``bound`` bytes at most, ``write(out)`` returns how many it wrote."""

    __slots__ = ("bound",)

    def __init__(self, bound: int) -> None:
        self.bound = bound

    def write(self, out: np.ndarray) -> int:
        raise NotImplementedError

    def split(self, count: int) -> list[Part | bytes]:
        """The same text as up to ``count`` Parts (and the bytes between them)."""
        return [self]


class _RowsPart(Part):
    __slots__ = ("brackets", "row", "row_bound", "values")

    def __init__(
        self, values: np.ndarray, row: RowTemplate, row_bound: int, brackets: bool = True
    ) -> None:
        self.values, self.row, self.row_bound, self.brackets = values, row, row_bound, brackets
        super().__init__(2 + len(values) * row_bound)

    def write(self, out: np.ndarray) -> int:
        row = self.row
        args = (row.decimals, row.scales, row.template, row.offsets)
        memo = np.full((len(row.decimals), 3), np.iinfo(np.int64).min, dtype=np.int64)
        written = write_rows(self.values, *args, out, self.row_bound, self.brackets, memo)
        assert written >= 0, "the bound is an upper bound"
        return written

    def split(self, count: int) -> list[Part | bytes]:
        """The same text as ``count`` Parts of rows and the commas and brackets
        between them, for writers working side by side."""
        out: list[Part | bytes] = [b"["] if self.brackets else []
        chunks = [c for c in np.array_split(self.values, count) if len(c)]
        for i, chunk in enumerate(chunks):
            if i:
                out.append(b",")
            out.append(_RowsPart(chunk, self.row, self.row_bound, brackets=False))
        return [*out, b"]"] if self.brackets else out


def json_rows_part(values: np.ndarray, row: RowTemplate) -> Part | bytes:
    """``values`` (n, k) as the JSON array of rows ``row`` describes: a Part for the
    compiled writer, or the text itself when fixed point cannot hold the values."""
    checked = _extent(values, row)
    if checked is None:
        return _json_rows_slow(values, row)
    values, extent = checked
    return _RowsPart(values, row, _row_bound(extent, row))


def json_rows_bound(values: np.ndarray, row: RowTemplate) -> int:
    """An upper bound on ``len(json_rows(values, row))``."""
    part = json_rows_part(values, row)
    return part.bound if isinstance(part, Part) else len(part)


def json_rows(values: np.ndarray, row: RowTemplate) -> bytes | memoryview:
    """``values`` (n, k) as the JSON array of rows ``row`` describes (bytes-like)."""
    part = json_rows_part(values, row)
    if not isinstance(part, Part):
        return part
    out = np.empty(part.bound, dtype=np.uint8)
    return memoryview(out[: part.write(out)])


def _json_rows_slow(values: np.ndarray, row: RowTemplate) -> bytes:
    """The same text through Python floats, for magnitudes fixed point cannot hold.
    Non-finite values become null (JSON has no NaN)."""

    def number(v: float, decimals: int) -> str:
        if not math.isfinite(v):
            return "null"
        return str(int(v)) if decimals == 0 else repr(float(v))

    decimals = [int(d) for d in row.decimals]
    values = np.asarray(values)
    if values.dtype.kind not in "iu":  # integers stay exact (ids beyond 2**53)
        values = values.astype(np.float64)
    rows = []
    for r in values.reshape(-1, len(decimals)).tolist():
        parts = [row.pieces[0]]
        for j, v in enumerate(r):
            parts += [number(v, decimals[j]), row.pieces[j + 1]]
        rows.append("".join(parts))
    return ("[" + ",".join(rows) + "]").encode()


# ---------------------------------------------------------------- base64 arrays


def b64_array(values: np.ndarray, dtype: str) -> str:
    """``values`` as little-endian ``dtype`` bytes (row-major), base64-encoded."""
    return base64.b64encode(np.ascontiguousarray(values, dtype=np.dtype(dtype)).tobytes()).decode()


def b64_size(count: int, dtype: str) -> int:
    """Length of :func:`b64_array`'s text for ``count`` numbers, plus its two quotes."""
    return encoded_size(count * np.dtype(dtype).itemsize) + 2


class _B64Part(Part):
    """Base64 of ``values`` as ``dtype`` bytes; converted only when written (a size
    bound needs none of it)."""

    __slots__ = ("dtype", "quoted", "values")

    def __init__(self, values: np.ndarray, dtype: np.dtype, quoted: bool = True) -> None:
        self.values, self.dtype, self.quoted = values, dtype, quoted
        super().__init__(encoded_size(values.size * dtype.itemsize) + 2 * quoted)

    def _data(self) -> np.ndarray:
        return np.ascontiguousarray(self.values, dtype=self.dtype).reshape(-1).view(np.uint8)

    def write(self, out: np.ndarray) -> int:
        if self.quoted:
            out[0] = out[self.bound - 1] = ord('"')
        text = out[int(self.quoted) : self.bound - int(self.quoted)]
        words = text[: text.size // 8 * 8].view(np.uint64)
        b64_encode(self._data(), PAIRS16, ALPHABET, text, words)
        return self.bound

    def split(self, count: int) -> list[Part | bytes]:
        """Chunks of a multiple of 3 bytes: each one's text is exactly its share."""
        data = self._data()
        share = -(-data.size // count)
        step = max(3, -(-share // 3) * 3)
        chunks = [
            _B64Part(data[i : i + step], np.dtype(np.uint8), quoted=False)
            for i in range(0, data.size, step)
        ]
        return [b'"', *chunks, b'"'] if self.quoted else list(chunks)


def b64_part(values: np.ndarray, dtype: str) -> Part:
    """:func:`b64_array`'s text in its quotes, as a Part (no Python string between)."""
    return _B64Part(values, np.dtype(dtype))


def from_b64(text: str, dtype: str, columns: int) -> np.ndarray:
    """The inverse of :func:`b64_array`: an (n, columns) native array."""
    try:
        raw = base64.b64decode(text, validate=True)
    except ValueError as exc:
        raise ValueError(f"not base64: {exc}") from None
    item = np.dtype(dtype).itemsize * columns
    if len(raw) % item:
        raise ValueError(f"{len(raw)} bytes is not a whole number of {item}-byte rows")
    array = np.frombuffer(raw, dtype=np.dtype(dtype)).reshape(-1, columns)
    return array.astype(np.dtype(dtype).newbyteorder("="))


def json_text(value: Any) -> bytes:
    return json.dumps(value, separators=(",", ":")).encode()


# ---------------------------------------------------------------------- fields


def downsample_field(field: np.ndarray, max_size: tuple[int, int] | None) -> tuple[np.ndarray, int]:
    """``field`` (h, w), shrunk by the smallest whole factor that fits ``max_size`` =
    (w, h); returns the field and the factor.

    Each output sample is the mean of the reachable (>= 0) cells of its block, or -1
    when the block has none (the field's "unreachable"); edge blocks may be partial."""
    field = np.asarray(field, dtype=np.float64)
    h, w = field.shape
    if max_size is None:
        return field, 1
    factor = max(1, math.ceil(w / max_size[0]), math.ceil(h / max_size[1]))
    if factor == 1:
        return field, 1
    out_h, out_w = math.ceil(h / factor), math.ceil(w / factor)
    padded = np.full((out_h * factor, out_w * factor), -1.0)
    padded[:h, :w] = field
    blocks = padded.reshape(out_h, factor, out_w, factor)
    reachable = blocks >= 0
    count = reachable.sum(axis=(1, 3))
    total = np.where(reachable, blocks, 0.0).sum(axis=(1, 3))
    return np.where(count > 0, total / np.maximum(count, 1), -1.0), factor
