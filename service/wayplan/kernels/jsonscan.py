"""A graph's row lists read straight from the request's JSON bytes, without the GIL.

A 200,000-node graph in the row form is 400,000 small JSON objects: parsing them into
Python dicts and validating those holds the GIL for about half a second. These kernels
find ``map.nodes`` and ``map.edges`` in the body and read their rows into columns.

They are an exact fast path, not a second JSON parser: they accept only what they can
read exactly as the general path would (integer ids, numbers whose double is exact by
one IEEE operation, the documented keys once each, no escapes) and answer ``FALL_BACK``
for anything else, which then takes the general path and gets its errors. Whatever
they do not read stays in the body for the general path to validate.
"""

import numpy as np
from numba import njit

from wayplan.kernels.config import JIT_NO_NRT

FALL_BACK = -1

_QUOTE, _BACKSLASH, _COLON, _COMMA = 34, 92, 58, 44
_LBRACE, _RBRACE, _LBRACKET, _RBRACKET = 123, 125, 91, 93
_MINUS, _PLUS, _DOT, _ZERO, _NINE = 45, 43, 46, 48, 57
_E_LOWER, _E_UPPER, _N_LOWER = 101, 69, 110

# Exact powers of ten as doubles: m * 10^k (or m / 10^-k) with m <= 2^53 and |k| <= 22
# is one correctly rounded IEEE operation, the value float() gives (Clinger's fast path).
_POW10 = np.array([10.0**k for k in range(23)])
_MAX_EXACT = 2**53
_MAX_DIGITS = 18  # fits int64 whatever the digits


@njit(inline="always", **JIT_NO_NRT)
def _space(buf, i, end):
    # Returns from inside the loop: a break here made every call ten times slower.
    while i < end:
        c = buf[i]
        if c != 32 and c != 10 and c != 13 and c != 9:
            return i
        i += 1
    return i


@njit(inline="always", **JIT_NO_NRT)
def _string_end(buf, i, end):
    """``buf[i]`` opens a string: (index after its closing quote, whether it holds a
    backslash), or (FALL_BACK, ...) if it never closes."""
    i += 1
    escaped = False
    while i < end:
        c = buf[i]
        if c == _QUOTE:
            return i + 1, escaped
        if c == _BACKSLASH:
            escaped = True
            i += 1
        i += 1
    return FALL_BACK, escaped


@njit(inline="always", **JIT_NO_NRT)
def _value_end(buf, i, end):
    """The index after the JSON value at ``buf[i]`` (its brackets balanced, strings
    skipped), FALL_BACK if the text ends first. What it skips is validated later."""
    depth = 0
    while i < end:
        c = buf[i]
        if c == _QUOTE:
            i, _ = _string_end(buf, i, end)
            if i < 0:
                return FALL_BACK
            if depth == 0:
                return i
            continue
        if c in (_LBRACE, _LBRACKET):
            depth += 1
        elif c in (_RBRACE, _RBRACKET):
            if depth == 0:
                return i  # the end of a scalar, and of what holds it
            depth -= 1
            if depth == 0:
                return i + 1
        elif depth == 0 and (c == _COMMA or c == 32 or c == 10 or c == 13 or c == 9):
            return i  # the end of a scalar
        i += 1
    return i if depth == 0 else FALL_BACK


@njit(inline="always", **JIT_NO_NRT)
def _key_index(buf, start, stop, keys, key_lengths):
    """The row of ``keys`` (one name per row, ``key_lengths[k]`` bytes) that the raw
    bytes ``buf[start:stop]`` (inside the quotes) spell, -1 if none."""
    size = stop - start
    for k in range(keys.shape[0]):
        if key_lengths[k] == size and _spells(buf, start, keys, k, size):
            return k
    return -1


@njit(inline="always", **JIT_NO_NRT)
def _spells(buf, start, keys, k, size):
    for j in range(size):  # noqa: SIM110 (a generator costs more in a kernel)
        if buf[start + j] != keys[k, j]:
            return False
    return True


@njit(inline="always", **JIT_NO_NRT)
def _member_key(buf, i, end, keys, key_lengths):
    """The member at ``buf[i]`` (a key, a colon): (the index of its value, the key's row
    in ``keys`` or -1); the index is FALL_BACK for an escaped key or bad structure."""
    if i >= end or buf[i] != _QUOTE:
        return FALL_BACK, -1
    key_end, escaped = _string_end(buf, i, end)
    if key_end < 0 or escaped:
        return FALL_BACK, -1
    k = _key_index(buf, i + 1, key_end - 1, keys, key_lengths)
    i = _space(buf, key_end, end)
    if i >= end or buf[i] != _COLON:
        return FALL_BACK, -1
    return _space(buf, i + 1, end), k


@njit(inline="always", **JIT_NO_NRT)
def _after_value(buf, i, end, close):
    """After a member's value: the index of the next member (past a comma), the index
    past the closing ``close`` negated minus 2, or FALL_BACK."""
    i = _space(buf, i, end)
    if i < end and buf[i] == _COMMA:
        return _space(buf, i + 1, end)
    if i < end and buf[i] == close:
        return -(i + 1) - 2
    return FALL_BACK


@njit(**JIT_NO_NRT)
def graph_row_spans(buf, map_key, map_key_length, list_keys, list_key_lengths, kind, spans):
    """``spans[0:2]`` and ``spans[2:4]``: the byte spans of the arrays ``map.nodes``
    and ``map.edges`` (``list_keys`` rows 0 and 1), when the body is an object with one
    ``map``, an object holding each of them once as an array; False (fall back)
    otherwise. Every other value is skipped, not validated, and each byte is visited
    once; but a map member ``list_keys[2]`` (its kind) that does not spell ``kind[0]``
    (a graph's kind, quoted) ends the scan: a grid's megabyte of cells is never walked."""
    spans[:] = -1
    end = buf.shape[0]
    i = _space(buf, 0, end)
    if i >= end or buf[i] != _LBRACE:
        return False
    i = _space(buf, i + 1, end)
    seen_map = False
    while i < end:
        i, k = _member_key(buf, i, end, map_key, map_key_length)
        if i < 0:
            return False
        if k == 0:
            if seen_map or i >= end or buf[i] != _LBRACE:
                return False  # a second "map" would win in the general path
            seen_map = True
            i = _space(buf, i + 1, end)
            while i < end and buf[i] != _RBRACE:
                i, k = _member_key(buf, i, end, list_keys, list_key_lengths)
                if i < 0 or ((k == 0 or k == 1) and (i >= end or buf[i] != _LBRACKET)):
                    return False  # not rows (columns: megabytes of base64 not to walk)
                value_end = _value_end(buf, i, end)
                if value_end < 0:
                    return False
                if k == 2:
                    size = value_end - i
                    if size != kind.shape[1] or not _spells(buf, i, kind, 0, size):
                        return False
                elif k >= 0:
                    if spans[2 * k] >= 0:
                        return False
                    spans[2 * k] = i
                    spans[2 * k + 1] = value_end
                i = _after_value(buf, value_end, end, _RBRACE)
                if i < -1:
                    i = -i - 2
                    break
                if i < 0:
                    return False
            else:
                i += 1  # an empty map
            value_end = i
        else:
            value_end = _value_end(buf, i, end)
            if value_end < 0:
                return False
        i = _after_value(buf, value_end, end, _RBRACE)
        if i < -1:
            break
        if i < 0:
            return False
    return seen_map and spans[0] >= 0 and spans[2] >= 0


@njit(**JIT_NO_NRT)
def count_rows_bound(buf, start, stop):
    """An upper bound of the rows in ``buf[start:stop]``: every row opens a brace."""
    count = 0
    for i in range(start, stop):
        if buf[i] == _LBRACE:
            count += 1
    return count


@njit(inline="always", **JIT_NO_NRT)
def _number(buf, i, end, integer):
    """The JSON number at ``buf[i]``: (index after it, its value as a double, as an
    int64, whether the double is exact). The index is FALL_BACK when the text is no
    JSON number, or when ``integer`` and it has a fraction, an exponent or over 18
    digits. The double is exact when one IEEE operation makes it (at most 18 digits,
    a mantissa up to 2^53, a decimal exponent within 22); else the caller has the
    text converted."""
    negative = False
    if i < end and buf[i] == _MINUS:
        negative = True
        i += 1
    if i >= end or buf[i] < _ZERO or buf[i] > _NINE:
        return FALL_BACK, 0.0, 0, False
    if buf[i] == _ZERO and i + 1 < end and _ZERO <= buf[i + 1] <= _NINE:
        return FALL_BACK, 0.0, 0, False  # a leading zero is no JSON number
    mantissa = 0
    digits = 0
    scale = 0
    while i < end and _ZERO <= buf[i] <= _NINE:
        if mantissa or buf[i] != _ZERO:
            digits += 1
        if digits <= _MAX_DIGITS:
            mantissa = mantissa * 10 + (buf[i] - _ZERO)
        i += 1
    if i < end and buf[i] == _DOT:
        if integer:
            return FALL_BACK, 0.0, 0, False
        i += 1
        if i >= end or buf[i] < _ZERO or buf[i] > _NINE:
            return FALL_BACK, 0.0, 0, False
        while i < end and _ZERO <= buf[i] <= _NINE:
            if mantissa or buf[i] != _ZERO:
                digits += 1
            if digits <= _MAX_DIGITS:
                mantissa = mantissa * 10 + (buf[i] - _ZERO)
            scale -= 1
            i += 1
    if i < end and (buf[i] == _E_LOWER or buf[i] == _E_UPPER):
        if integer:
            return FALL_BACK, 0.0, 0, False
        i += 1
        exponent_negative = False
        if i < end and (buf[i] == _MINUS or buf[i] == _PLUS):
            exponent_negative = buf[i] == _MINUS
            i += 1
        if i >= end or buf[i] < _ZERO or buf[i] > _NINE:
            return FALL_BACK, 0.0, 0, False
        exponent = 0
        while i < end and _ZERO <= buf[i] <= _NINE:
            if exponent < 10000:
                exponent = exponent * 10 + (buf[i] - _ZERO)
            i += 1
        scale += -exponent if exponent_negative else exponent
    if digits > _MAX_DIGITS:
        return (FALL_BACK if integer else i), 0.0, 0, False
    if mantissa == 0:
        value = 0.0  # any scale: exact
    elif mantissa > _MAX_EXACT or scale > 22 or scale < -22:
        return i, 0.0, 0, False
    elif scale >= 0:
        value = float(mantissa) * _POW10[scale]
    else:
        value = float(mantissa) / _POW10[-scale]
    if negative:
        return i, -value, -mantissa, True
    return i, value, mantissa, True


@njit(inline="always", **JIT_NO_NRT)
def _null_end(buf, i, end):
    """The index after a ``null`` at ``buf[i]``, FALL_BACK if there is none."""
    # n u l l
    if i + 4 <= end and buf[i] == 110 and buf[i + 1] == 117 and buf[i + 2] == buf[i + 3] == 108:
        return i + 4
    return FALL_BACK


@njit(inline="always", **JIT_NO_NRT)
def _defer(buf, start, stop, column, row, pending_text, pending_at, pending):
    """Keep the text of a number the scanner cannot make exact (NUL-padded), and
    where it goes, for the caller to convert; False if there is no room (or the text
    is too long)."""
    n = pending[0]
    width = pending_text.shape[1]
    if n >= pending_text.shape[0] or stop - start >= width:
        return False
    for j in range(stop - start):
        pending_text[n, j] = buf[start + j]
    for j in range(stop - start, width):
        pending_text[n, j] = 0  # numpy's bytes strings are NUL-padded
    pending_at[n, 0] = column
    pending_at[n, 1] = row
    pending[0] = n + 1
    return True


@njit(inline="always", **JIT_NO_NRT)
def _row(buf, i, end, layout, ints, floats, row, pending_text, pending_at, pending):
    """The row object at ``buf[i]`` into column ``row``: (the index after it, the mask
    of the keys it gave), the index FALL_BACK if it is not read exactly. ``layout``:
    (keys, key_lengths, integral, optional, slot), as ``read_rows`` takes them."""
    keys, key_lengths, integral, optional, slot = layout
    if buf[i] != _LBRACE:
        return FALL_BACK, 0
    for k in range(keys.shape[0]):
        if optional[k]:
            floats[slot[k], row] = np.nan
    seen = 0
    i = _space(buf, i + 1, end)
    while i < end:
        i, k = _member_key(buf, i, end, keys, key_lengths)
        if i < 0 or k < 0 or seen & (1 << k):
            return FALL_BACK, 0  # an empty row, an escape, an unknown key, a key twice
        seen |= 1 << k
        if optional[k] and i < end and buf[i] == _N_LOWER:
            i = _null_end(buf, i, end)
            if i < 0:
                return FALL_BACK, 0
        else:
            start = i
            i, value, whole, exact = _number(buf, i, end, integral[k])
            if i < 0:
                return FALL_BACK, 0
            if integral[k]:
                ints[slot[k], row] = whole
            elif not optional[k] and (value < 0.0 or (buf[start] == _MINUS and not exact)):
                return FALL_BACK, 0  # a negative cost: the general path's error
            elif exact:
                floats[slot[k], row] = value
            elif not _defer(buf, start, i, slot[k], row, pending_text, pending_at, pending):
                return FALL_BACK, 0
        i = _after_value(buf, i, end, _RBRACE)
        if i < -1:
            return -i - 2, seen
        if i < 0:
            return FALL_BACK, 0
    return FALL_BACK, 0


@njit(**JIT_NO_NRT)
def read_rows(
    buf,
    start,
    stop,
    keys,
    key_lengths,
    integral,
    optional,
    slot,
    ints,
    floats,
    pending_text,
    pending_at,
    pending,
):
    """Read the array of row objects ``buf[start:stop]``: row ``r``'s value of key
    ``keys[k]`` (``key_lengths[k]`` bytes) goes to ``ints[slot[k], r]`` if
    ``integral[k]``, else to ``floats[slot[k], r]`` (NaN when ``optional[k]`` and
    null or absent). A float not exact by one IEEE operation is left for the caller:
    its text in ``pending_text[p]`` (NUL-ended), its ``(slot, row)`` in
    ``pending_at[p]``, ``pending[0]`` counting them. Returns the row count, or
    FALL_BACK: more rows than the buffers hold, more deferred numbers than
    ``pending_text`` holds, any other key, a key twice, a required key missing, an
    integer not exact, a negative number where the key is required (a cost)."""
    layout = (keys, key_lengths, integral, optional, slot)
    i = _space(buf, start + 1, stop)
    if i < stop and buf[i] == _RBRACKET:
        return 0 if i + 1 == stop else FALL_BACK
    capacity = max(ints.shape[1], floats.shape[1])
    required = 0
    for k in range(keys.shape[0]):
        if not optional[k]:
            required |= 1 << k
    rows = 0
    while i < stop and rows < capacity:
        i, seen = _row(buf, i, stop, layout, ints, floats, rows, pending_text, pending_at, pending)
        if i < 0 or seen & required != required:
            return FALL_BACK
        rows += 1
        i = _after_value(buf, i, stop, _RBRACKET)
        if i < -1:
            return rows if -i - 2 == stop else FALL_BACK
        if i < 0:
            return FALL_BACK
    return FALL_BACK
