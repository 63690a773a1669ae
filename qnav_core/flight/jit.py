"""Whether a flight runs on the compiled kernel, and the one sentence that says why not.

The kernel (``kernel.py``) needs numba, an optional dependency (the ``fast`` extra). ``QNAV_JIT``
chooses: ``0`` the plain twin (``simulate._fly``); ``1`` the kernel, compiled in this process if
numba's cache does not hold it yet; unset (``auto``), the kernel where it pays: for a flight whose
plain loop would take longer than importing numba (or where numba is imported already), once the
cache holds it (``warm.py`` compiles it in the background the first time).

Where numba cannot load here (not installed; built for another numpy: numba checks the numpy
version when imported, so a Blender whose bundled numpy it does not support lands here; any other
import error; no writable folder for its cache) the flight runs on the twin and its log carries
one note, never an error. numba caches the kernel beside the module (``__pycache__``), else in the
user's cache folder (``~/.cache/numba``), or in ``NUMBA_CACHE_DIR`` where that is set; where none
is writable, compiling again on every run would cost more than the plain flight: the twin flies.
"""

from __future__ import annotations

import functools
import sys
import warnings
from collections.abc import Callable
from types import ModuleType

from ..base.jit import ENV, OFF, ON, mode  # noqa: F401 - the flight's switch, re-exported

PLAIN_STEP_S = 45e-6
"""Wall time of one plain step (controller and RK4), s: 43 us measured on the project's
machine (``benchmarks/flight.py``)."""
NUMBA_IMPORT_S = 0.7
"""Wall time of ``import numba`` and loading the cached kernel, s (0.6-0.8 s measured)."""


class KernelUnavailable(Exception):
    """The compiled kernel cannot run here (yet); the message is the note to show, ``then``
    what to call once the plain twin has flown (start the background compiler), if anything."""

    def __init__(self, note: str, then: Callable[[], None] | None = None):
        super().__init__(note)
        self.then = then


def pays(steps: float) -> bool:
    """Whether the kernel is worth loading for a flight of about ``steps`` steps: numba is
    imported already, or the plain loop would take longer than importing it."""
    return "numba" in sys.modules or steps * PLAIN_STEP_S > NUMBA_IMPORT_S


def load_kernel() -> tuple[ModuleType | None, str | None]:
    """The kernel module, or None and the note that says why not."""
    return _import_kernel()


@functools.cache
def _import_kernel() -> tuple[ModuleType | None, str | None]:
    """Import numba and the kernel once per process; any failure becomes the note."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from . import kernel
    except ModuleNotFoundError as err:
        if err.name is not None and err.name.split(".")[0] in {"numba", "llvmlite"}:
            return None, plain_note("numba is not installed (pip install 'qnav[fast]')")
        return None, plain_note(f"numba did not load ({one_line(err)})")
    except Exception as err:  # noqa: BLE001 - whatever stops numba here, qnav still flies
        if "no locator available" in str(err):
            return None, plain_note("no writable folder for numba's cache (set NUMBA_CACHE_DIR)")
        return None, plain_note(f"numba did not load ({one_line(err)})")
    return kernel, None


def plain_note(why: str) -> str:
    """The note of a flight on the plain twin."""
    return f"the flight ran on the plain simulator (30-40x slower): {why}"


def one_line(err: BaseException) -> str:
    """An exception in one short line."""
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text[:160]}" if text else type(err).__name__
