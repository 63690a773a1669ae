"""qnav's Blender side: scene settings, the Plan & Fly panel and its operators, and the scene
builders (everything that touches bpy). The core (``qnav_core``) never imports from here.

Registration collects each module's ``CLASSES``; ``unregister`` undoes exactly what
``register`` did, so the add-on can be enabled and disabled any number of times.
"""

from __future__ import annotations

from . import ops, panels, props, replan

CLASSES = props.CLASSES + ops.CLASSES + panels.CLASSES


def register() -> None:
    import bpy

    for cls in CLASSES:
        bpy.utils.register_class(cls)
    props.register()
    replan.register()


def unregister() -> None:
    import bpy

    replan.unregister()
    props.unregister()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
