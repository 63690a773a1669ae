"""The bpy helpers every part's builder shares: qnav's tag and collections, removing what qnav
made, and tagged materials, meshes, curves and keyframes.

Every data-block qnav makes carries the ``qnav`` tag and every object sits in a part of the
``qnav`` collection, so that a rebuild or ``clear`` touches only qnav's own objects and data.
Bulk data goes through ``foreach_set`` (curve points, keyframes): one call per array, not one
per item.
"""

from __future__ import annotations

import bmesh
import bpy
import numpy as np

from ..compat import material_nodes
from ..names import COLLECTION, DRONE_NAME, PART, TAG, part_collection, team_collection
from ..names import PARTS as PARTS  # here since before names.py: draw re-exports it


def tag(block: bpy.types.ID) -> bpy.types.ID:
    """Mark a data-block as qnav's, so that clear() may remove it."""
    block[TAG] = True
    return block


def collection(scene: bpy.types.Scene, part: str | None = None) -> bpy.types.Collection:
    """The ``qnav`` collection (or one of its parts), created and linked on first use."""
    root = bpy.data.collections.get(COLLECTION)
    if root is None:
        root = tag(bpy.data.collections.new(COLLECTION))
    if root.name not in scene.collection.children:
        scene.collection.children.link(root)
    if part is None:
        return root
    name = part_collection(part)
    sub = bpy.data.collections.get(name)
    if sub is None:
        sub = tag(bpy.data.collections.new(name))
    if sub.name not in root.children:
        root.children.link(sub)
    return sub


def _tagged_child(parent: bpy.types.Collection, name: str, keys: dict) -> bpy.types.Collection:
    """The child of ``parent`` whose custom properties are ``keys``, made (named ``name``) and
    linked on first use: found by its keys, since Blender cuts long names."""
    for sub in parent.children:
        if all(sub.get(k) == v for k, v in keys.items()):
            return sub
    sub = tag(bpy.data.collections.new(name))
    for k, v in keys.items():
        sub[k] = v
    parent.children.link(sub)
    return sub


def team_part(scene: bpy.types.Scene, name: str, part: str) -> bpy.types.Collection:
    """Drone ``name``'s collection of ``part`` (``qnav > qnav team NAME > qnav team NAME
    PART``), made on first use: hiding ``qnav team NAME`` hides everything of that drone."""
    group = _tagged_child(collection(scene), team_collection(name), {DRONE_NAME: name})
    return _tagged_child(group, team_collection(name, part), {DRONE_NAME: name, PART: part})


def part_collections(part: str) -> list[bpy.types.Collection]:
    """Every collection holding ``part``: the single mission's (``qnav path``) and each team
    drone's (``qnav team NAME path``)."""
    own = bpy.data.collections.get(part_collection(part))
    found = [own] if own is not None else []
    return found + [c for c in bpy.data.collections if c.get(PART) == part and c.get(TAG)]


def clear(scene: bpy.types.Scene, keep: tuple[str, ...] = ()) -> None:
    """Remove every qnav object, collection and data-block; nothing of the user's. ``keep``
    names parts to leave as they are (the map the user edits, its markers)."""
    root = bpy.data.collections.get(COLLECTION)
    if root is not None:
        kept = {part_collection(part) for part in keep}
        subs = [sub for sub in root.children_recursive if sub.name not in kept]
        objects = {obj for sub in subs for obj in sub.objects}
        if kept:  # the parts stay, emptied: undoing a removed-and-remade part lost objects on 5.3
            subs = []
        else:
            objects |= set(root.objects)
            subs.append(root)
        # One batch call: removing thousands of objects one by one is quadratic.
        bpy.data.batch_remove(list(objects) + subs)
    # Data first, then the materials and actions it used (they lose their users once it is gone).
    for kinds in (("meshes", "curves", "cameras", "lights", "worlds"), ("materials", "actions")):
        leftovers = [block for kind in kinds for block in getattr(bpy.data, kind)
                     if block.get(TAG) and block.users == 0]
        if leftovers:
            bpy.data.batch_remove(leftovers)


def material(name: str, rgba: tuple[float, float, float, float]) -> bpy.types.Material:
    """A tagged material of one colour (shared by name): its viewport colour (Workbench) and
    its node colour (Cycles, EEVEE)."""
    full = f"qnav {name}"
    mat = bpy.data.materials.get(full)
    if mat is not None and mat.get(TAG):
        return mat
    mat = tag(bpy.data.materials.new(full))
    mat.diffuse_color = rgba
    nodes = material_nodes(mat).nodes
    bsdf = nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = rgba
        if "Alpha" in bsdf.inputs:
            bsdf.inputs["Alpha"].default_value = rgba[3]
    if rgba[3] < 1.0 and hasattr(mat, "blend_method"):
        mat.blend_method = "BLEND"
    return mat


def link(obj: bpy.types.Object, part: bpy.types.Collection) -> bpy.types.Object:
    """Put a new object in its part of the ``qnav`` collection."""
    part.objects.link(obj)
    return obj


def box_mesh(name: str) -> bpy.types.Mesh:
    """A unit cube centred on the origin (8 vertices, 6 faces): scaled per block."""
    mesh = tag(bpy.data.meshes.new(name))
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bm.to_mesh(mesh)
    bm.free()
    return mesh


UNIT_CUBE_CORNERS = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
UNIT_CUBE_QUADS = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4],
                            [1, 5, 7, 3]])
"""A box's 8 corners (x, y, z in {0, 1}, min to max) and its 6 faces, wound outwards."""


def boxes_mesh(name: str, boxes: np.ndarray) -> bpy.types.Mesh:
    """One mesh of many boxes (xmin, ymin, zmin, xmax, ymax, zmax) in world coordinates, made
    in bulk: drawn as one object where nothing is picked one by one (the inflated shells)."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 6)
    lo, size = boxes[:, None, :3], boxes[:, None, 3:] - boxes[:, None, :3]
    verts = (lo + UNIT_CUBE_CORNERS[None] * size).reshape(-1, 3)
    faces = (UNIT_CUBE_QUADS[None] + 8 * np.arange(len(boxes))[:, None, None]).reshape(-1, 4)
    mesh = tag(bpy.data.meshes.new(name))
    mesh.from_pydata(verts.tolist(), [], faces.tolist())
    return mesh


def sphere_mesh(name: str, radius: float) -> bpy.types.Mesh:
    """A coarse UV sphere of ``radius`` (m) about the origin (12 x 8 segments: markers and
    waypoints are small on screen)."""
    mesh = tag(bpy.data.meshes.new(name))
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=12, v_segments=8, radius=radius)
    bm.to_mesh(mesh)
    bm.free()
    return mesh


def ring_mesh(name: str, radius: float, tube: float, segments: int = 32,
              sides: int = 8) -> bpy.types.Mesh:
    """A torus in the xy plane about the origin: ``radius`` (m) to its tube's centre, ``tube``
    (m) the tube's radius; ``segments`` round the ring, ``sides`` round the tube (a marker
    that is never large on screen needs no more)."""
    u = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)[:, None]
    v = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)[None, :]
    reach = radius + tube * np.cos(v) + 0.0 * u
    verts = np.stack([reach * np.cos(u), reach * np.sin(u),
                      np.broadcast_to(tube * np.sin(v), reach.shape)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    i2, j2 = (i + 1) % segments, (j + 1) % sides
    faces = np.stack([i * sides + j, i2 * sides + j, i2 * sides + j2, i * sides + j2],
                     axis=-1).reshape(-1, 4)
    mesh = tag(bpy.data.meshes.new(name))
    mesh.from_pydata(verts.tolist(), [], faces.tolist())
    return mesh


def poly_curve(name: str, part: bpy.types.Collection, runs: list[np.ndarray], bevel: float,
               materials: list[bpy.types.Material],
               indices: list[int] | None = None) -> bpy.types.Object:
    """One curve object with a poly spline per run of points (N, 3), as tubes of radius
    ``bevel`` (m; loose mesh edges would not render); spline k uses material ``indices[k]``."""
    curve = tag(bpy.data.curves.new(name, "CURVE"))
    curve.dimensions = "3D"
    curve.bevel_depth = bevel
    curve.bevel_resolution = 2
    curve.use_fill_caps = True
    for mat in materials:
        curve.materials.append(mat)
    for k, points in enumerate(runs):
        spline = curve.splines.new("POLY")
        spline.points.add(len(points) - 1)
        xyzw = np.ones((len(points), 4), dtype=np.float32)
        xyzw[:, :3] = points
        spline.points.foreach_set("co", xyzw.ravel())
        if indices is not None:
            spline.material_index = indices[k]
    return link(bpy.data.objects.new(name, curve), part)


def animate(owner: bpy.types.ID, name: str) -> bpy.types.Action:
    """A new tagged action, assigned to ``owner`` (an object, or a curve's data)."""
    action = tag(bpy.data.actions.new(name))
    owner.animation_data_create()
    owner.animation_data.action = action
    return action


def keyframes(fcurve: bpy.types.FCurve, frames: np.ndarray, values: np.ndarray,
              interpolation: str = "LINEAR") -> None:
    """All keyframes of an F-curve at once, linearly interpolated (``CONSTANT``: held until the
    next, a cut)."""
    points = fcurve.keyframe_points
    points.add(len(frames))
    points.foreach_set("co", np.c_[frames, values].astype(np.float32).ravel())
    kind = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items[interpolation].value
    points.foreach_set("interpolation", np.full(len(frames), kind, dtype=np.int32))
    fcurve.update()


def read_all(objects: bpy.types.bpy_prop_collection, prop: str, width: int) -> np.ndarray:
    """Every object's float property ``prop`` (``width`` numbers each), in one call: reading
    the city's 1,213 world matrices one object at a time took 17 ms, ``foreach_get`` 0.1 ms.
    Matrices come back as Blender stores them (columns first): see ``world_matrices``."""
    values = np.empty(len(objects) * width, dtype=np.float32)
    objects.foreach_get(prop, values)
    return values.reshape(len(objects), width)


def world_matrices(objects: bpy.types.bpy_prop_collection) -> np.ndarray:
    """Every object's world matrix, (n, 4, 4) rows first, float32 as Blender keeps them."""
    return read_all(objects, "matrix_world", 16).reshape(-1, 4, 4).transpose(0, 2, 1)
