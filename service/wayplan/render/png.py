"""A minimal PNG writer for RGB arrays: every row unfiltered, one zlib stream at level 1.

Pillow's encoder tries a filter per row, which costs more than the compression itself
on a picture of a map (1000 x 1000: 43 ms at level 1 against 17 ms here, and 304 KB
against 232 KB: flat areas compress well without filters). Pillow reads these files.

Measured on the three 1000 x 1000 pictures of ``bench/render_bench.py`` (random map,
maze, maze with a heat map): level 2 is 4-13% smaller for 5-15% more time, level 3
12-30% more time, level 6 three to four times the time; the Sub or Up filter on every
row is larger and no faster, zlib's RLE strategy no faster and up to three times
larger on a heat map. Level 1 without filters stays the choice.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def encode_rgb(rgb: np.ndarray, *, level: int = 1) -> bytes:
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
        + _chunk(b"IDAT", zlib.compress(rows, level))  # the buffer itself: no bytes copy
        + _chunk(b"IEND", b"")
    )
