"""Whether the compiled kernels are ready, and their compilation in the background when they are not.

The flight kernel and the compiled planners (``planning/kernel.py``) are compiled together,
under one ready marker whose stamp covers both sources (``mission/kernels.py`` loads both).

Compiling the kernel takes numba 13-25 s of one core (measured on the project's machine), longer
than the plain twin flies most missions. So a flight that finds numba's cache cold flies on the
twin, then starts a separate process (at the lowest priority) that compiles the kernel into the
cache; the next flights load it from there in milliseconds. ``QNAV_JIT=1`` compiles in the
flight's own process instead (tests, benchmarks). Beside numba's cache, three files of qnav's:

- ``qnav-flight-kernel.pyXY.ready``: written once the kernel loaded or compiled; where numba
  caches beside the module (the usual case) and this marker is missing for the current kernel,
  the cache is surely cold and the flight does not even import numba (0.5-0.8 s);
- ``....compiling``: the lock that keeps a second compiler from starting (stale after 10 min);
- ``....failed``: the note of a kernel that cannot compile or load here, so that it is not tried
  again until qnav, numba or Python changes.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import sys
import time
import zlib
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from ..base.jit import mode
from .jit import load_kernel, one_line, plain_note

KERNEL_FILE = Path(__file__).with_name("kernel.py")
PLANNER_KERNEL_FILE = Path(__file__).parents[1] / "planning" / "kernel.py"
"""The compiled planners: compiled with the flight kernel, under one marker."""
TAG = f"py{sys.version_info[0]}{sys.version_info[1]}-{zlib.crc32(sys.version.encode()):08x}"
"""numba's caches are per Python (``kernel.fly-LINE.py311.nbi``), and qnav's files beside them
per build of it too: a venv's 3.11.7 and Debian's 3.11.2 (its Blender) on one checkout each
rewrote the one ``py311`` marker, and each then found the cache cold and compiled again."""
READY, LOCK, FAILED = (f"qnav-flight-kernel.{TAG}.{end}" for end in ("ready", "compiling", "failed"))
LOCK_TTL_S = 600.0
"""A lock older than this is a compiler that died: another may start."""


def folder(kernel: ModuleType) -> Path:
    """The folder numba caches the kernel in (writable: numba checked it)."""
    return Path(kernel.fly.stats.cache_path)


def in_tree_folder() -> Path | None:
    """``__pycache__`` beside ``kernel.py`` where numba surely caches there (no
    ``NUMBA_CACHE_DIR``, no other locators, the folder writable), found without importing numba."""
    if os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("NUMBA_CACHE_LOCATOR_CLASSES"):
        return None
    here = KERNEL_FILE.parent / "__pycache__"
    writable = os.access(here, os.W_OK) if here.is_dir() else os.access(here.parent, os.W_OK)
    return here if writable else None


def stamp() -> str:
    """What a compiled kernel depends on: its source, numba's version and Python's."""
    import hashlib
    import importlib.metadata  # here, not at import: 30 ms that most flights never need

    try:
        numba = importlib.metadata.version("numba")
    except importlib.metadata.PackageNotFoundError:
        numba = "none"
    sources = KERNEL_FILE.read_bytes() + PLANNER_KERNEL_FILE.read_bytes()
    return hashlib.sha256(sources + f"{numba} {sys.version}".encode()).hexdigest()


def cold_cache() -> Path | None:
    """numba's cache folder where it is surely cold: numba caches beside the module and no
    kernel of this stamp was ready there. None: perhaps warm (numba's cache will tell)."""
    here = in_tree_folder()
    return here if here is not None and _recorded(here / READY) is None else None


@functools.cache
def preload() -> None:
    """Import numba and the kernel, once, in a process that flies many flights (a worker of
    ``qnav bench``): with numba in, every later flight of the process runs compiled, the short
    ones too (``jit.pays``), for one import (0.5-0.8 s) instead of the plain loop's time every
    flight. Nothing where ``QNAV_JIT`` is off or the cache is surely cold: then the flights run
    as in any process (and a long one starts the compiler)."""
    if mode() != "off" and cold_cache() is None:
        load_kernel()


def mark_ready(here: Path) -> None:
    """Record that the current kernel is in numba's cache in ``here``."""
    if _recorded(here / READY) is None:
        try:
            (here / READY).write_text(stamp())
        except OSError:
            pass  # only a hint: the next flight imports numba and asks its cache


def compile_in_background(here: Path) -> tuple[str, Callable[[], None] | None]:
    """Claim the compiling of the kernel (cached in ``here``), unless another process is at it,
    it failed here before or numba is missing: the note of the flight flown meanwhile on the
    twin, and what starts the compiler (None: nothing to start). The caller starts it once its
    flight is flown, never beside it: the compiler would halve the flight's speed on a machine
    whose cores share their execution units (measured: 15 s against 7.5 s plain for the city)."""
    if importlib.util.find_spec("numba") is None:
        return plain_note("numba is not installed (pip install 'qnav[fast]')"), None
    failure = _recorded(here / FAILED)
    if failure is not None:
        return failure, None
    lock = here / LOCK
    if lock.exists() and time.time() - lock.stat().st_mtime < LOCK_TTL_S:
        return plain_note("the flight kernel is compiling in the background, once"), None
    try:
        here.mkdir(exist_ok=True)
        lock.write_text(str(os.getpid()))
    except OSError as err:
        return plain_note(f"the flight kernel could not start compiling ({one_line(err)})"), None
    return ("compiling the flight kernel, once, in the background (10-25 s), after this flight,"
            " which ran on the plain simulator: the next ones run compiled", lambda: _spawn(lock))


def _spawn(lock: Path) -> None:
    """``compiled.compile_kernel()`` in a detached process with this process's import path
    (the lock lifted if it cannot start)."""
    import subprocess

    package = __name__.rsplit(".", 1)[0]
    root = Path(__file__).resolve().parents[package.count(".") + 1]
    top = package.rsplit(".", 1)[0]
    # The planners' kernel too (its source is in the stamp): named here, not imported, as the
    # flight layer does not import the planning layer.
    code = (f"import sys; sys.path.insert(0, {str(root)!r}); "
            f"from {package}.compiled import compile_kernel; compile_kernel(); "
            f"from {top}.planning.compiled import warm_up; warm_up(compile_here=True)")
    try:
        subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True, close_fds=True)
    except OSError:
        lock.unlink(missing_ok=True)  # the next flight tries again


def finish(here: Path | None, failure: str | None) -> None:
    """The background compiler's last act: the kernel marked ready (or its failure's note
    recorded) and the lock lifted."""
    if here is None:
        return
    if failure is None:
        mark_ready(here)
    else:
        (here / FAILED).write_text(f"{stamp()}\n{failure}")
    (here / LOCK).unlink(missing_ok=True)


def _recorded(path: Path) -> str | None:
    """What ``path`` records for the current stamp (the text after it; "" for a bare marker),
    or None if it is missing or about another kernel."""
    try:
        recorded, _, text = path.read_text().partition("\n")
    except OSError:
        return None
    return text.strip() if recorded == stamp() else None
