"""Whether the compiled kernel is ready, and its compilation in the background when it is not.

Compiling the kernel takes numba about 10 s of one core (measured: 10-12 s on the project's
machine), longer than the plain twin flies most missions. So a flight that finds numba's cache
cold flies on the twin, and starts a separate process that compiles the kernel into the cache
(once: a lock file beside the cache keeps others from starting another, a failure marker keeps
a kernel that cannot compile here from being tried again until qnav or numba changes); the next
flights load it from the cache in milliseconds. ``QNAV_JIT=1`` compiles in the flight's own
process instead (tests, benchmarks).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path
from types import ModuleType

from .jit import _reason, plain_note

TAG = f"py{sys.version_info[0]}{sys.version_info[1]}"
"""numba's caches are per Python (``kernel.fly-LINE.py311.nbi``): so are the lock and the marker."""
LOCK = f"qnav-flight-kernel.{TAG}.compiling"
FAILED = f"qnav-flight-kernel.{TAG}.failed"
LOCK_TTL_S = 600.0
"""A lock older than this is a compiler that died: another may start."""


def cached(dispatcher, args: tuple) -> bool:
    """Whether ``dispatcher`` (a numba ``@njit(cache=True)`` function) has machine code for
    ``args`` (and two ints) without compiling: in memory, or loaded now from numba's cache.

    This is numba's own ``Dispatcher.compile`` up to its cache miss; if numba's internals have
    moved, True: the call then loads or compiles as numba does (``tests/core/test_kernel.py``
    holds that they have not)."""
    try:
        from numba.core.compiler_lock import global_compiler_lock

        types = tuple(dispatcher.typeof_pyval(a) for a in (*args, 0, 0))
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


def folder(kernel: ModuleType) -> Path:
    """The folder numba caches the kernel in (writable: numba checked it)."""
    return Path(kernel.fly.stats.cache_path)


def stamp(kernel: ModuleType) -> str:
    """What a compiled kernel depends on: its source, numba's and Python's versions."""
    import numba

    text = Path(kernel.__file__).read_bytes() + f"{numba.__version__} {sys.version}".encode()
    return hashlib.sha256(text).hexdigest()[:16]


def compile_in_background(kernel: ModuleType) -> str:
    """Start compiling the kernel in another process (unless one is at it, or it failed here
    before); the note of the flight that runs on the twin meanwhile."""
    here = folder(kernel)
    failure = _failure(here / FAILED, stamp(kernel))
    if failure:
        return plain_note(f"the flight kernel did not compile here ({failure})")
    lock = here / LOCK
    if lock.exists() and time.time() - lock.stat().st_mtime < LOCK_TTL_S:
        return plain_note("the flight kernel is compiling in the background, once")
    try:
        lock.write_text(str(os.getpid()))
        _spawn(kernel)
    except OSError as err:
        lock.unlink(missing_ok=True)
        return plain_note(f"the flight kernel could not start compiling ({_reason(err)})")
    return ("compiling the flight kernel, once, in the background (about 10 s): this flight ran"
            " on the plain simulator, the next ones run compiled")


def _spawn(kernel: ModuleType) -> None:
    """``compiled.compile_kernel()`` in a detached process, with this process's import path."""
    package = kernel.__name__.rsplit(".", 1)[0]
    root = Path(kernel.__file__).resolve().parents[package.count(".") + 1]
    code = (f"import sys; sys.path.insert(0, {str(root)!r}); "
            f"from {package}.compiled import compile_kernel; compile_kernel()")
    subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                     start_new_session=True, close_fds=True)


def finish(kernel: ModuleType, error: str | None) -> None:
    """The background compiler's last act: the lock lifted, a failure recorded."""
    here = folder(kernel)
    if error is not None:
        (here / FAILED).write_text(f"{stamp(kernel)}\n{error}")
    (here / LOCK).unlink(missing_ok=True)


def _failure(path: Path, current: str) -> str | None:
    """The reason a kernel of this ``current`` stamp failed to compile here, if it did."""
    try:
        recorded, _, reason = path.read_text().partition("\n")
    except OSError:
        return None
    return reason.strip() or "unknown" if recorded == current else None
