"""Start-up of a process that plans once (``wayplan plan``): loading its kernels from the
numba cache without numba's compiler context.

Before it loads anything from its cache, numba refreshes its target context: it imports
and registers every implementation it has for *compiling* (about a hundred modules, among
them ``numba.np.arraymath``, whose check for BLAS imports all of ``scipy.linalg``) and
fills the typing tables. That was 0.15-0.25 s of a 0.7 s plan that compiles nothing.
Loading compiled code needs only the runtime and the symbols the code links against:
numba's C helpers (registered when the context is created), the runtime's
(``rtsys.initialize``) and the hash secret (registered by importing
``numba.cpython.hashing``). Inside ``kernels_loaded_without_compiler`` a cache load does
just that. A kernel the cache does not hold is compiled as always: numba's compiler
refreshes the context itself first.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any


def _light_load(cache: Any, sig: Any, target_context: Any) -> Any:
    """numba's ``Cache.load_overload`` without its ``target_context.refresh()``."""
    from numba.core.runtime import nrt

    nrt.rtsys.initialize(target_context)
    with cache._guard_against_spurious_io_errors():
        return cache._load_overload(sig, target_context)


@contextlib.contextmanager
def kernels_loaded_without_compiler() -> Iterator[None]:
    """Within: kernels loaded from the numba cache skip numba's compiler context (see the
    module's docstring). Left as numba has it where its cache is not the one this was
    written for."""
    from numba.core import caching

    cache = caching.Cache
    if not all(
        hasattr(cache, name) for name in ("_load_overload", "_guard_against_spurious_io_errors")
    ):
        yield
        return
    import numba.cpython.hashing  # noqa: F401  (its import registers the hash secret)

    full_load = cache.load_overload
    cache.load_overload = _light_load
    try:
        yield
    finally:
        cache.load_overload = full_load
