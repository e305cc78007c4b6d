"""A minimal PNG writer for RGB arrays: every row unfiltered, one zlib stream written by
zlib-ng at level 2.

Pillow's encoder tries a filter per row, which costs more than the compression itself
on a picture of a map (1000 x 1000: 43 ms at level 1 against 17 ms for zlib here, and
304 KB against 232 KB: flat areas compress well without filters). Pillow reads these
files: zlib-ng writes the standard zlib format.

Measured on the three 1000 x 1000 pictures of ``bench/render_bench.py`` (random map,
maze, maze with a heat map), CPU ms / KB: zlib level 1 16.2 / 333, 13.9 / 297,
17.5 / 427; zlib-ng level 2 8.7 / 282, 8.1 / 276, 14.3 / 410 (its level 1 is faster
still but half as large again, level 3 smaller and slower; zlib's own level 2 is
4-13% smaller than its level 1 for 5-15% more time). The Sub or Up filter on every row
is larger and no faster, the RLE strategy up to three times larger on a heat map.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
from zlib_ng import zlib_ng

SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def encode_rgb(rgb: np.ndarray, *, level: int = 2) -> bytes:
    """PNG bytes of a (height, width, 3) uint8 array (row 0 the top of the picture)."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError("expected a (height, width, 3) uint8 array")
    height, width = rgb.shape[:2]
    if height == 0 or width == 0:
        raise ValueError("a PNG needs at least one pixel")
    rows = np.empty((height, 1 + 3 * width), dtype=np.uint8)
    rows[:, 0] = 0  # filter byte of each row: none
    rows[:, 1:] = rgb.reshape(height, 3 * width)
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB
    return (
        SIGNATURE
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib_ng.compress(rows, level))  # the buffer itself: no copy
        + _chunk(b"IEND", b"")
    )
