"""Compiled search kernels. They import only numpy and numba, take flat arrays the
caller allocated, fill them, and return a status code; they never raise or log.

Every kernel is resumable: it runs at most ``budget`` expansions per call and
keeps its position in a small ``state`` array, so the Python wrapper can check
the deadline and cancellation between slices (numba has no clock).
"""
