"""Entry point of the qnav Blender extension (the repository root is the extension's source).

Blender loads this file as ``bl_ext.<repo>.qnav``; it only hands over to ``blender_addon``.
Nothing else imports it: the core is the ``qnav_core`` package.
"""


def register() -> None:
    from .blender_addon import register as register_addon

    register_addon()


def unregister() -> None:
    from .blender_addon import unregister as unregister_addon

    unregister_addon()
