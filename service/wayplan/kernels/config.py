"""Compiler options and codes shared by every kernel."""

# cache: compiled code persists across processes (NUMBA_CACHE_DIR); nogil: a
# thread pool runs kernels on both cores at once.
JIT = {"cache": True, "nogil": True}
# For kernels that allocate nothing: no reference counting. Otherwise every array
# handed to a helper costs an NRT incref/decref call pair, even inlined: on the JSON
# row scan (kernels/jsonscan.py) that was 5 times the time of the scan itself.
JIT_NO_NRT = {**JIT, "_nrt": False}

# Kernel return codes.
RUNNING = 0  # budget spent, call again
FOUND = 1  # goal reached
EXHAUSTED = 2  # nothing left to expand: no path
HEAP_FULL = 3  # the caller compacts the heap (kernels/heap.py), then calls again

# Padded cell codes: 0..252 is the traversal cost of entering the cell. A search
# owns its padded copy and marks expanded cells CLOSED in it, so one byte load
# per neighbour answers "blocked or done?". BLOCKED marks obstacles, unknown
# space that is not allowed, and the one-cell border.
CLOSED = 254
BLOCKED = 255

# Diagonal-move rules (a diagonal step between two orthogonal neighbours).
DIAGONAL_ALWAYS = 0  # always allowed, even between two blocked cells
DIAGONAL_AT_MOST_ONE_BLOCKED = 1  # allowed unless both side cells are blocked
DIAGONAL_NO_CORNER_CUTTING = 2  # only if both side cells are free (Moving AI)

# Heuristics.
H_ZERO = 0
H_OCTILE = 1
H_EUCLIDEAN = 2
H_MANHATTAN = 3
H_CHEBYSHEV = 4
