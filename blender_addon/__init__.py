"""qnav's Blender side: scene settings, the Plan & Fly panel and its operators, and the scene
builders (everything that touches bpy). The core (``qnav_core``) never imports from here.

Registration collects each module's ``CLASSES``; ``unregister`` undoes exactly what
``register`` did, so the add-on can be enabled and disabled any number of times. The modules
with bpy are imported by ``register`` (and ``CLASSES`` on first use), not by importing the
package: the bpy-free parts of ``render`` (its options and the tasks of a split render) must
load where only a Blender binary renders.
"""

from __future__ import annotations

from typing import Any


def classes() -> list:
    """Every class the add-on registers, in registration order."""
    from . import ops, panels, props

    return props.CLASSES + ops.CLASSES + panels.CLASSES


def __getattr__(name: str) -> Any:
    if name == "CLASSES":
        return classes()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


BLAS_THREADS = "1"
"""BLAS threads for the libraries the missions load later (scipy's OpenBLAS): as the CLI asks
(``qnav_core/cli/commands.py``). A mission's BLAS calls are small, and with two threads on a
busy two-core machine the trajectory's optimiser waited 0.7 s on them where one thread took
0.1 s (the window map's re-plan)."""


def register() -> None:
    import os

    import bpy

    os.environ.setdefault("OPENBLAS_NUM_THREADS", BLAS_THREADS)

    from . import overlay, props, replan

    for cls in classes():
        bpy.utils.register_class(cls)
    props.register()
    replan.register()
    overlay.register()


def unregister() -> None:
    import bpy

    from . import overlay, props, replan

    overlay.unregister()
    replan.unregister()
    props.unregister()
    for cls in reversed(classes()):
        bpy.utils.unregister_class(cls)
