"""The compiled kernels' one switch (``QNAV_JIT``) and numba's cache lookup, shared by the
flight's kernel (``flight/``) and the planners' (``planning/``): neither layer imports the other.
Nothing here imports numba."""

from __future__ import annotations

import os

ENV = "QNAV_JIT"
"""The environment variable: ``0`` (or ``off``, ``false``, ``no``) the plain twins, ``1`` (or
``on``, ``true``, ``yes``) the kernels always, anything else ``auto``."""

OFF = frozenset({"0", "off", "false", "no"})
ON = frozenset({"1", "on", "true", "yes"})


def mode() -> str:
    """``off``, ``on`` or ``auto``, from ``QNAV_JIT`` (read at every call: a test may set it)."""
    value = os.environ.get(ENV, "").strip().lower()
    return "off" if value in OFF else ("on" if value in ON else "auto")


def cached(dispatcher, args: tuple) -> bool:
    """Whether ``dispatcher`` (a numba ``@njit(cache=True)`` function) has machine code for
    ``args`` without compiling: in memory, or loaded now from numba's cache.

    This is numba's own ``Dispatcher.compile`` up to its cache miss; if numba's internals have
    moved, True: the call then loads or compiles as numba does (``tests/core/test_kernel.py``
    holds that they have not)."""
    try:
        from numba.core.compiler_lock import global_compiler_lock

        types = tuple(dispatcher.typeof_pyval(a) for a in args)
        if types in dispatcher.overloads:
            return True
        with global_compiler_lock:
            cres = dispatcher._cache.load_overload(types, dispatcher.targetctx)
            if cres is None:
                return False
            dispatcher.targetctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
            dispatcher.add_overload(cres)
            dispatcher._cache_hits[types] += 1
        return True
    except Exception:  # noqa: BLE001 - numba's internals changed: let numba decide
        return True
