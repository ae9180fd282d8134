"""Whether numba's on-disk cache of rodplan's compiled kernels is cold.

The kernels (``@numba.njit(cache=True)``) are compiled on their first call and cached in the
package's ``__pycache__``; a cached function is valid while its source file keeps its
modification time and size. On a new machine, after a fresh install or an edit of a kernel's
source, the first call compiles, which takes tens of seconds; the command line says so
before it happens (:func:`rodplan.commands.common.announce_compiling`).
"""

from __future__ import annotations

import sys

#: the modules whose kernels every 3-D plan uses
KERNEL_MODULES = ("rodplan.mechanics._kernel", "rodplan.collision.geometry")


def cache_is_cold() -> bool:
    """True if one of the 3-D rod's kernel modules (``KERNEL_MODULES``: the rod's mechanics
    and the collision geometry) has none of its compiled functions cached (valid).

    Other modules with kernels (the planar rod's) are left out: a user who never plans a
    planar rod never compiles them, and must not be told at every run that they are cold.
    Reads numba's cache index files through numba's own (internal) cache objects; if that
    fails, says False.
    """
    import rodplan.collision
    import rodplan.mechanics  # noqa: F401  (load the kernels' modules)

    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    for name in KERNEL_MODULES:
        module = sys.modules.get(name)
        if module is None:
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
