"""qnav's Blender side: scene builders, operators and the Plan & Fly panel (everything using bpy).

A stub until the add-on issue: it registers nothing yet. The core (``qnav_core``) never imports
from here.
"""

CLASSES: tuple = ()


def register() -> None:
    """Register the add-on's classes with Blender (none yet)."""


def unregister() -> None:
    """Unregister what ``register`` registered (nothing yet)."""
