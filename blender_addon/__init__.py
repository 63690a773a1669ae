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


def register() -> None:
    import bpy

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
