"""Whether numba's on-disk cache of rodplan's compiled kernels is cold.

The kernels (``@numba.njit(cache=True)``) are compiled on their first call and cached in the
package's ``__pycache__``; a cached function is valid while its source file keeps its
modification time and size. On a new machine, after a fresh install or an edit of a kernel's
source, the first call compiles, which takes tens of seconds; the command line says so
before it happens (:func:`rodplan.commands.common.announce_compiling`).
"""

from __future__ import annotations

import sys


def cache_is_cold() -> bool:
    """True if some module of rodplan with numba kernels has none of them cached (valid).

    Looks at the compiled functions of every loaded rodplan module, after loading the two
    that hold kernels (the rod's mechanics and the collision geometry). Reads numba's cache
    index files through numba's own (internal) cache objects; if that fails, says False.
    """
    import rodplan.collision
    import rodplan.mechanics  # noqa: F401  (load the kernels' modules)

    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    for name, module in list(sys.modules.items()):
        if not name.startswith("rodplan.") or module is None:
            continue
        try:
            files = [f._cache._cache_file for f in vars(module).values()
                     if isinstance(f, CPUDispatcher) and f.__module__ == name
                     and hasattr(f._cache, "_cache_file")]  # cache=True
            if not files:
                continue
            cached = any(cf._load_index() for cf in files)
        except Exception:  # numba's internals changed: do not guess
            return False
        if not cached:
            return True
    return False
