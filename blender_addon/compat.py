"""The few places where Blender's Python API differs between the versions qnav supports.

Blender 4.4 introduced slotted actions (``action.fcurve_ensure_for_datablock``) and 5.0 drops
``action.fcurves``; Debian's Blender 3.4 has only the latter. EEVEE's engine id changed in 4.2
and again in 5.0. Blender 5 puts video behind ``image_settings.media_type = "VIDEO"`` (the
``FFMPEG`` file format appears only then). In Blender 5 materials and worlds always use nodes:
their ``use_nodes`` raises a DeprecationWarning (removed in 6.0), so it is set only before 5.0.
The ``gpu`` module's built-in shaders have unprefixed names (``UNIFORM_COLOR``) from 3.4 on
and lost the ``3D_`` prefixed ones in 4.0 (Debian's 3.4 has both); points have their own
shader (``POINT_UNIFORM_COLOR``, a ``size`` uniform) in 4.x, which 3.4 lacks. ``FCurveKeyframePoints.clear``
is 4.0+. Everything version-dependent goes through here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import bpy

if TYPE_CHECKING:  # the gpu module loads only where a window draws
    from gpu import types as gpu_types


def fcurve(action: bpy.types.Action, owner: bpy.types.ID, data_path: str,
           index: int) -> bpy.types.FCurve:
    """The F-curve of ``action`` for ``owner.data_path[index]`` on any supported Blender: the
    existing one (a drawing updated in place), else a new one (a new action's)."""
    if hasattr(action, "fcurve_ensure_for_datablock"):  # 4.4+: finds or makes
        return action.fcurve_ensure_for_datablock(owner, data_path, index=index)
    found = action.fcurves.find(data_path, index=index)
    return found if found is not None else action.fcurves.new(data_path, index=index)


def clear_keyframes(fcurve: bpy.types.FCurve) -> None:
    """Remove every keyframe of ``fcurve`` (one call on 4.0+, one per key before)."""
    points = fcurve.keyframe_points
    if hasattr(points, "clear"):
        points.clear()
        return
    for point in reversed(list(points)):
        points.remove(point, fast=True)


SHADER_PREFIX = "3D_" if bpy.app.version < (3, 4, 0) else ""
"""Before 3.4 the 3D built-in shaders were ``3D_UNIFORM_COLOR`` and so on; 4.0 removed those."""


def builtin_shader(kind: str) -> gpu_types.GPUShader:
    """The ``gpu`` built-in shader ``kind`` (``UNIFORM_COLOR``, ``SMOOTH_COLOR``,
    ``POLYLINE_UNIFORM_COLOR``, ``POLYLINE_SMOOTH_COLOR``) under this Blender's name for it.
    Needs a window's GPU context (never call it in background mode)."""
    import gpu

    return gpu.shader.from_builtin(SHADER_PREFIX + kind)


def point_shader() -> tuple[gpu_types.GPUShader, bool]:
    """The shader for round points of one colour, and whether it sizes them itself (a ``size``
    uniform: ``POINT_UNIFORM_COLOR`` of Blender 4.x on, where core profiles ignore
    ``gpu.state.point_size_set``); before that ``UNIFORM_COLOR`` with the state's point size."""
    try:
        return builtin_shader("POINT_UNIFORM_COLOR"), True
    except ValueError:
        return builtin_shader("UNIFORM_COLOR"), False


def eevee_engine() -> str:
    """EEVEE's engine id in this Blender."""
    return "BLENDER_EEVEE_NEXT" if (4, 2, 0) <= bpy.app.version < (5, 0, 0) else "BLENDER_EEVEE"


def set_output(image_settings, file_format: str) -> None:
    """Write stills as ``file_format`` (e.g. ``PNG``) or video (``FFMPEG``) on any supported
    Blender: 5.x wants the media type first, older ones have no such setting."""
    if hasattr(image_settings, "media_type"):
        image_settings.media_type = "VIDEO" if file_format == "FFMPEG" else "IMAGE"
    image_settings.file_format = file_format


NODES_ALWAYS = bpy.app.version >= (5, 0, 0)
"""Materials and worlds always use nodes (``use_nodes`` deprecated, gone in Blender 6.0)."""


def material_nodes(mat: bpy.types.Material) -> bpy.types.NodeTree:
    """The material's node tree, made on Blender 4 (where nodes are off until asked for)."""
    if not NODES_ALWAYS:
        mat.use_nodes = True
    return mat.node_tree


def set_world_color(world: bpy.types.World, rgb: tuple[float, float, float]) -> None:
    """A plain background of ``rgb`` in every engine: the world's colour (Workbench, and Cycles
    and EEVEE on Blender 4 with nodes off) and, where worlds always use nodes (5.x), its
    Background node's colour."""
    world.color = rgb
    if not NODES_ALWAYS:
        world.use_nodes = False
        return
    tree = world.node_tree
    if tree is None:
        return
    background = next((n for n in tree.nodes if n.type == "BACKGROUND"), None)
    if background is None:
        background = tree.nodes.new("ShaderNodeBackground")
        output = next((n for n in tree.nodes if n.type == "OUTPUT_WORLD"), None)
        if output is None:
            output = tree.nodes.new("ShaderNodeOutputWorld")
        tree.links.new(background.outputs["Background"], output.inputs["Surface"])
    background.inputs["Color"].default_value = (*rgb, 1.0)
    background.inputs["Strength"].default_value = 1.0


def confirm(window_manager, operator, event, title: str, message: str, text: str) -> set[str]:
    """Blender's confirmation popup for ``operator``: with a title, a message and the button's
    word on 4.1+ (where ``invoke_confirm`` takes them), the plain "OK?" popup before."""
    if bpy.app.version >= (4, 1, 0):
        return window_manager.invoke_confirm(operator, event, title=title, message=message,
                                             confirm_text=text, icon="WARNING")
    return window_manager.invoke_confirm(operator, event)


HAS_PROGRESS = "progress" in bpy.types.UILayout.bl_rna.functions
"""``UILayout.progress`` (a progress bar in a panel) is Blender 4.0+."""


def progress(layout, factor: float, text: str) -> None:
    """A progress bar at ``factor`` (0-1) with ``text`` on 4.0+; a label with the percentage
    before."""
    if HAS_PROGRESS:
        layout.progress(factor=factor, type="BAR", text=text)
    else:
        layout.label(text=f"{text} ({100 * factor:.0f} %)", icon="TIME")
