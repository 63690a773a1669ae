"""The compiled kernels of a process, loaded together: the flight's (``flight/warm.py``) and the
planners' (``planning/compiled.py``), for the processes that plan and fly many missions (the
add-on, ``qnav bench``'s workers) or one whose flight will load numba anyway."""

from __future__ import annotations

import functools

from ..base.jit import mode
from ..flight import warm
from ..planning import compiled


@functools.cache
def preload_kernels() -> bool:
    """Import numba and load both kernels from numba's cache, once a process, and run the
    planners' once (``compiled.warm_up``), never compiling: nothing where ``QNAV_JIT`` is off
    or the cache is surely cold. True when the planners' kernel is ready."""
    if mode() == "off" or warm.cold_cache() is not None:
        return False
    warm.preload()
    return compiled.warm_up(compile_here=False)
