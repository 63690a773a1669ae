"""One BLAS thread for qnav's small linear algebra, through threadpoolctl (the control scipy's
documentation points to for BLAS threads).

scipy's L-BFGS-B (the time allocation) calls its bundled OpenBLAS on matrices of a few dozen
rows, where a second thread only waits: on this 2-core machine with the other core busy (the
second worker of ``qnav bench``, Blender's own thread, another test), OpenBLAS's spinning
threads made the city's allocation 2.7 s instead of 0.25 s; with one thread it took 0.68 s under
the same load. Without threadpoolctl (a Blender extension built without it), nothing is limited.
"""

from __future__ import annotations

import functools
import sys
from contextlib import AbstractContextManager, nullcontext


def one_blas_thread() -> AbstractContextManager:
    """A context in which the loaded BLAS libraries use one thread each (restored after)."""
    controller = _controller("scipy.linalg" in sys.modules)
    return nullcontext() if controller is None else controller.limit(limits=1, user_api="blas")


@functools.cache
def _controller(scipy_loaded: bool):  # noqa: ARG001 - a key: scipy's OpenBLAS loads with it
    """The libraries' controller (3 ms to make, 20 us to use), made again once scipy's linear
    algebra, and so its OpenBLAS, is loaded."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:
        return None
    return ThreadpoolController()
