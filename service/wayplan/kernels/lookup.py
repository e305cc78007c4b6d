"""Cell values through a lookup table, without the GIL: a map's bytes become costs in
one pass that also finds the first value the table does not accept."""

from numba import njit

from wayplan.kernels.config import JIT_NO_NRT

REJECT = 0  # ``accepted[value] == REJECT``: the value is not allowed


@njit(**JIT_NO_NRT)
def lookup_cells(values, table, accepted, out):
    """``out[i] = table[values[i]]`` for uint8 ``values``; returns the index of the first
    value with ``accepted[value] == REJECT`` (``out`` is then incomplete), or -1."""
    for i in range(values.shape[0]):
        value = values[i]
        if accepted[value] == REJECT:
            return i
        out[i] = table[value]
    return -1
