"""qnav's compiled kernels (the planners' and the flight's) loaded once into Blender's Python,
so that every Plan & Fly and re-plan plans and flies compiled (``qnav_core.mission.kernels``)."""

from __future__ import annotations

import bpy
import numpy as np


def preload() -> None:
    """Import numba with the compiled flight kernel and planners once (1-1.5 s, once: planning
    would otherwise run on the plain twins, ``qnav_core.planning.compiled``, and short flights
    too, ``qnav_core.flight.jit.pays``). In a window on the main thread at the next turn of
    Blender's loop, not in a thread: Debian's Blender 3.4 crashed when a thread imported beside
    a running transform; without a window (the bpy module, ``blender -b``) at once."""
    if _KERNELS["loaded"]:
        return
    if bpy.app.background:
        _load()
    elif not bpy.app.timers.is_registered(_load):
        bpy.app.timers.register(_load, first_interval=0.0)


_KERNELS = {"loaded": False}


def _load() -> None:
    """numba, the kernel modules, and their machine code from numba's cache (nothing where the
    cache is cold or ``QNAV_JIT`` is off: ``preload_kernels``); a 20 ms hover then flies the flight
    kernel here, not in a re-plan's first compiled flight (0.7 s of it otherwise)."""
    from qnav_core.flight.simulate import simulate
    from qnav_core.mission.kernels import preload_kernels
    from qnav_core.mission.run import hover
    from qnav_core.vehicles import load_vehicle

    _KERNELS["loaded"] = True
    preload_kernels()
    simulate(hover(np.zeros(3), 0.02), load_vehicle())
