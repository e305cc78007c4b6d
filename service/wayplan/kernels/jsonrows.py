"""A compiled JSON writer for long arrays of numbers (path poses, cells).

Writing a 250k-pose path through Python objects costs ~100x the search that found
it, so rows of numbers are written straight into a preallocated byte buffer:
``[row,row,...]``, each row ``piece0 v0 piece1 v1 ... piece_k``. A value is written in
fixed point with ``decimals`` digits (trailing zeros trimmed, at least one kept),
or as an integer when ``decimals`` is 0. The caller guarantees finite values whose
magnitude fits (``|v| * 10**decimals < 2**53``); see :mod:`wayplan.wire`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wayplan.kernels.config import JIT, JIT_NO_NRT

COMMA = 44
DOT = 46
MINUS = 45
ZERO = 48
OPEN = 91
CLOSE = 93


# "00" .. "99": two digits per table load and per division, half the divisions of
# one digit at a time. Digits are worked out in unsigned arithmetic: a constant
# divisor is then a multiply and a shift, without the sign fix-ups of floor division.
_PAIRS = np.frombuffer("".join(f"{i:02d}" for i in range(100)).encode(), dtype=np.uint8).copy()
_1 = np.uint64(1)
_2 = np.uint64(2)
_10 = np.uint64(10)
_100 = np.uint64(100)
_10K = np.uint64(10_000)
_MILLION = np.uint64(1_000_000)


@njit(inline="always", **JIT)
def _digit_count(value: np.uint64) -> int:
    # Below 10**9 (every coordinate; most ids) by comparisons that add up without a
    # branch: the count changes from one row to the next, which a loop's exit branch
    # would mispredict.
    if value < np.uint64(1_000_000_000):
        return (
            1
            + (value >= _10)
            + (value >= _100)
            + (value >= np.uint64(1000))
            + (value >= _10K)
            + (value >= np.uint64(100_000))
            + (value >= _MILLION)
            + (value >= np.uint64(10_000_000))
            + (value >= np.uint64(100_000_000))
        )
    digits = 1
    while value >= _100:
        value //= _100
        digits += 2
    return digits + 1 if value >= _10 else digits


@njit(inline="always", **JIT)
def _put_digits(out: np.ndarray, end: int, value: np.uint64, digits: int) -> None:
    """The last ``digits`` decimal digits of ``value`` at ``out[end - digits:end]``."""
    pos = end
    while digits >= 2:
        rest = value // _100
        pair = _2 * (value - rest * _100)
        value = rest
        out[pos - 1] = _PAIRS[pair + _1]
        out[pos - 2] = _PAIRS[pair]
        pos -= 2
        digits -= 2
    if digits:
        out[pos - 1] = _PAIRS[_2 * (value % _10) + _1]  # "0d": its second character


@njit(inline="always", **JIT)
def _put_int(out: np.ndarray, pos: int, value: np.uint64) -> int:
    """``value`` in decimal at ``out[pos:]``; returns the new position."""
    digits = _digit_count(value)
    _put_digits(out, pos + digits, value, digits)
    return pos + digits


@njit(inline="always", **JIT)
def _put_micro(out: np.ndarray, pos: int, frac: np.uint64) -> int:
    """``.`` and the 6-digit fraction ``frac`` at ``out[pos:]`` without its trailing
    zeros (one digit stays), all without a branch; returns the new position."""
    high = frac // _10K
    rest = frac - high * _10K
    mid = rest // _100
    low = _2 * (rest - mid * _100)
    high *= _2
    mid *= _2
    out[pos] = DOT
    out[pos + 1] = _PAIRS[high]
    out[pos + 2] = _PAIRS[high + _1]
    out[pos + 3] = _PAIRS[mid]
    out[pos + 4] = _PAIRS[mid + _1]
    out[pos + 5] = _PAIRS[low]
    out[pos + 6] = _PAIRS[low + _1]
    zeros = (
        (frac % _10 == 0)
        + (frac % _100 == 0)
        + (frac % np.uint64(1000) == 0)
        + (frac % _10K == 0)
        + (frac % np.uint64(100_000) == 0)
    )
    return pos + 7 - zeros


@njit(**JIT)
def column_extent(values: np.ndarray) -> tuple[np.ndarray, bool]:
    """The largest magnitude in each column of ``values`` (n, k), and whether every
    value is finite: one pass, for the writer's size bound and its range check."""
    n, k = values.shape
    extent = np.zeros(k, dtype=np.float64)
    finite = True
    for i in range(n):
        for j in range(k):
            v = values[i, j]
            if not np.isfinite(v):
                finite = False
            elif abs(v) > extent[j]:
                extent[j] = abs(v)
    return extent, finite


@njit(**JIT_NO_NRT)
def write_rows(
    values: np.ndarray,  # (n, k) float64
    decimals: np.ndarray,  # (k,) int64, 0..9
    scales: np.ndarray,  # (k,) int64, 10 ** decimals
    template: np.ndarray,  # uint8, the k + 1 pieces back to back
    offsets: np.ndarray,  # (k + 2,) int64: piece j is template[offsets[j]:offsets[j + 1]]
    out: np.ndarray,  # uint8, the buffer
    row_bound: int,  # most bytes one row (with its comma) can take
    brackets: bool,  # False: the rows alone, one piece of a longer array
    memo: np.ndarray,  # (k, 3) int64 scratch, column 0 set below any scaled value
) -> int:
    """Write ``[row,...]`` (or ``row,...``) into ``out``; the byte count, or -1 if
    ``out`` is too small.

    A value's text depends on its scaled integer alone, and along a path's straight
    runs a column repeats the row before (x or y, the yaw): ``memo[j]`` keeps column
    j's last scaled value and where its text was written, and a repeat copies those
    bytes instead of working out the digits (a quarter of a 250k-pose path's time)."""
    n, k = values.shape
    if out.size < 2:
        return -1
    pos = 0
    if brackets:
        out[pos] = OPEN
        pos += 1
    for i in range(n):
        if pos + row_bound + 1 > out.size:
            return -1
        if i:
            out[pos] = COMMA
            pos += 1
        for j in range(k + 1):
            for t in range(offsets[j], offsets[j + 1]):
                out[pos] = template[t]
                pos += 1
            if j == k:
                break
            d = decimals[j]
            scaled = np.int64(np.rint(values[i, j] * scales[j]))
            if scaled == memo[j, 0]:
                written_at = memo[j, 1]
                size = memo[j, 2]
                for t in range(size):
                    out[pos + t] = out[written_at + t]
                memo[j, 1] = pos  # the nearest copy, still in cache
                pos += size
                continue
            start = pos
            # The sign without a branch (a yaw's sign is a coin toss).
            out[pos] = MINUS
            negative = scaled < 0
            pos += negative
            magnitude = np.uint64(-scaled if negative else scaled)
            if d == 0:
                pos = _put_int(out, pos, magnitude)
            elif d == 6:
                whole = magnitude // _MILLION
                pos = _put_int(out, pos, whole)
                pos = _put_micro(out, pos, magnitude - whole * _MILLION)
            else:
                scale = np.uint64(scales[j])
                whole = magnitude // scale
                pos = _put_int(out, pos, whole)
                out[pos] = DOT
                # All d digits, then the trailing zeros dropped (at least one digit kept).
                _put_digits(out, pos + 1 + d, magnitude - whole * scale, d)
                end = pos + 1 + d
                while end > pos + 2 and out[end - 1] == ZERO:
                    end -= 1
                pos = end
            memo[j, 0] = scaled
            memo[j, 1] = start
            memo[j, 2] = pos - start
    if brackets:
        out[pos] = CLOSE
        pos += 1
    return pos
