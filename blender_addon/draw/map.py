"""The map: its boundary (a wireframe), a ground plane, one cube per block in the block's
colour (each its own object, so that it can be picked and edited), and the blocks' inflated
shells (the planner's margin, translucent orange): one mesh, since they follow from the blocks
and the margin and are never picked."""

from __future__ import annotations

import bpy
import numpy as np

from qnav_core.scene.drawing import Arrays, drawing_scale

from .. import names
from .bpyutil import box_mesh, boxes_mesh, collection, link, material

GROUND_RGBA = (0.82, 0.82, 0.8, 1.0)
INFLATED_RGBA = (0.95, 0.55, 0.15, 0.25)
DEFAULT_BLOCK_RGB = 128.0
"""Grey (0-255) for maps without block colours."""


def _blocks(part: bpy.types.Collection, boxes: np.ndarray,
            colors: np.ndarray) -> list[bpy.types.Object]:
    """One object per box (xmin, ymin, zmin, xmax, ymax, zmax) in its colour (0-255), each
    remembering the file's numbers; boxes of one colour share one cube mesh and its material
    (so the colour shows in Workbench's material mode, Cycles and EEVEE alike)."""
    meshes: dict = {}
    objects = []
    for i, (box, rgb) in enumerate(zip(boxes, colors)):
        rgba = (*(np.asarray(rgb, dtype=float) / 255.0), 1.0)
        key = tuple(round(float(c), 3) for c in rgba)
        mesh = meshes.get(key)
        if mesh is None:
            mesh = meshes[key] = box_mesh(f"qnav block cube {len(meshes)}")
            label = " ".join(f"{c:.3f}" for c in key)
            mesh.materials.append(material(f"block {label}", key))
        obj = bpy.data.objects.new(names.block(i), mesh)
        obj.location = (box[:3] + box[3:]) / 2.0
        obj.scale = box[3:] - box[:3]
        obj.color = rgba
        remember(obj, names.ROLE_BLOCK, box, index=i, rgb=rgb)
        objects.append(link(obj, part))
    return objects


def remember(obj: bpy.types.Object, role: str, box, index: int | None = None,
             rgb=None) -> None:
    """Keep what the file said on the object (custom properties are doubles, Blender's
    transforms 32-bit floats): saving an unmoved block writes the file's own numbers back."""
    obj[names.ROLE] = role
    obj[names.BOX] = [float(v) for v in box]
    if index is not None:
        obj[names.INDEX] = index
    if rgb is not None:
        obj[names.RGB] = [float(v) for v in rgb]


def build_map(scene: bpy.types.Scene, data: Arrays, inflated: bool = True) -> dict[str, int]:
    """Boundary wireframe, a ground plane (renders only), one cube per block in its colour,
    inflated shells (translucent orange, one object); returns the counts of blocks and
    shells."""
    part = collection(scene, "map")
    b = np.asarray(data["boundary"], dtype=float)
    bound = bpy.data.objects.new(names.BOUNDARY, box_mesh(names.BOUNDARY))
    bound.location = (b[:3] + b[3:]) / 2.0
    bound.scale = b[3:] - b[:3]
    bound.display_type = "WIRE"
    bound.hide_render = True
    remember(bound, names.ROLE_BOUNDARY, b)
    link(bound, part)
    ground_mesh = box_mesh(names.GROUND)
    ground_mesh.materials.append(material("ground", GROUND_RGBA))
    ground = link(bpy.data.objects.new(names.GROUND, ground_mesh), part)
    thickness = 0.01 * drawing_scale(b)
    ground.location = ((b[0] + b[3]) / 2, (b[1] + b[4]) / 2, b[2] - thickness / 2 - 1e-3)
    ground.scale = (b[3] - b[0], b[4] - b[1], thickness)
    ground.hide_viewport = True  # in the viewport it would hide what sits on the floor
    ground.hide_select = True
    ground[names.ROLE] = names.ROLE_GROUND
    blocks = np.asarray(data["blocks"]).reshape(-1, 6)
    colors = data.get("colors")
    if colors is None:
        colors = np.full((len(blocks), 3), DEFAULT_BLOCK_RGB)
    cubes = _blocks(part, blocks, np.asarray(colors).reshape(-1, 3))
    shells = build_shells(scene, blocks, float(data["margin"])) if inflated else 0
    return {"blocks": len(cubes), "inflated": shells}


def build_shells(scene: bpy.types.Scene, blocks: np.ndarray, margin: float) -> int:
    """The blocks grown by ``margin`` (m) as one translucent object (nothing if there are no
    blocks); returns how many shells it holds."""
    blocks = np.asarray(blocks, dtype=float).reshape(-1, 6)
    if not len(blocks):
        return 0
    mesh = boxes_mesh("qnav inflated", np.c_[blocks[:, :3] - margin, blocks[:, 3:] + margin])
    mesh.materials.append(material("inflated", INFLATED_RGBA))
    shell = link(bpy.data.objects.new("qnav inflated", mesh), collection(scene, "inflated"))
    shell.color = INFLATED_RGBA
    shell.hide_select = True  # clicks go through to the block inside
    return len(blocks)
