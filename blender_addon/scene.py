"""Scene builders: a mission's arrays (``mission.npz``) as Blender objects, all inside one
``qnav`` collection with one sub-collection per part, so that a rebuild or ``clear`` touches
only qnav's own objects and data (every data-block qnav makes carries the ``qnav`` tag).

Bulk data goes through ``foreach_set`` (vertices, edges, curve points, keyframes): one call per
array, not one per item. Frames: Blender's world is qnav's (z up, metres).
"""

from __future__ import annotations

import math

import bmesh
import bpy
import numpy as np
from mathutils import Vector

from .compat import new_fcurve

COLLECTION = "qnav"
PARTS = ("map", "inflated", "tree", "path", "trajectory", "drone", "cameras", "markers")
MARKERS = {"start": (0.9, 0.1, 0.1, 1.0), "goal": (0.1, 0.8, 0.1, 1.0)}
"""Start in red, goal in green: spheres the user may drag, read back before planning."""
TAG = "qnav"
FPS = 30
SPEED_BINS = 8
"""The trajectory is coloured by speed in this many bins, blue (slow) to red (fast)."""
ROTOR_VISUAL_SPEED = 25.0
"""rad/s of the drawn rotors: the real 2,000 rad/s would alias to stillness at 30 fps."""


def _tag(block):
    block[TAG] = True
    return block


def collection(scene: bpy.types.Scene, part: str | None = None) -> bpy.types.Collection:
    """The ``qnav`` collection (or one of its parts), created and linked on first use."""
    root = bpy.data.collections.get(COLLECTION)
    if root is None:
        root = _tag(bpy.data.collections.new(COLLECTION))
    if root.name not in scene.collection.children:
        scene.collection.children.link(root)
    if part is None:
        return root
    name = f"{COLLECTION} {part}"
    sub = bpy.data.collections.get(name)
    if sub is None:
        sub = _tag(bpy.data.collections.new(name))
    if sub.name not in root.children:
        root.children.link(sub)
    return sub


def clear(scene: bpy.types.Scene) -> None:
    """Remove every qnav object, collection and data-block; nothing of the user's."""
    root = bpy.data.collections.get(COLLECTION)
    if root is not None:
        objects = {obj for sub in list(root.children_recursive) + [root] for obj in sub.objects}
        # One batch call: removing thousands of objects one by one is quadratic.
        bpy.data.batch_remove(list(objects) + list(root.children_recursive) + [root])
    # Data first, then the materials it used (they only lose their users once it is gone).
    for kinds in (("meshes", "curves", "actions", "cameras"), ("materials",)):
        leftovers = [block for kind in kinds for block in getattr(bpy.data, kind)
                     if block.get(TAG) and block.users == 0]
        if leftovers:
            bpy.data.batch_remove(leftovers)


def _material(name: str, rgba, from_object: bool = False) -> bpy.types.Material:
    """A tagged material; ``from_object`` takes its colour from each object's ``color``."""
    full = f"qnav {name}"
    mat = bpy.data.materials.get(full)
    if mat is not None and mat.get(TAG):
        return mat
    mat = _tag(bpy.data.materials.new(full))
    mat.diffuse_color = rgba
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    bsdf = nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = rgba
        if "Alpha" in bsdf.inputs:
            bsdf.inputs["Alpha"].default_value = rgba[3]
        if from_object:
            info = nodes.new("ShaderNodeObjectInfo")
            mat.node_tree.links.new(info.outputs["Color"], bsdf.inputs["Base Color"])
    if rgba[3] < 1.0 and hasattr(mat, "blend_method"):
        mat.blend_method = "BLEND"
    return mat


def _link(obj: bpy.types.Object, part: bpy.types.Collection) -> bpy.types.Object:
    part.objects.link(obj)
    return obj


def _box_mesh(name: str) -> bpy.types.Mesh:
    """A unit cube centred on the origin (8 vertices, 6 faces): scaled per block."""
    mesh = _tag(bpy.data.meshes.new(name))
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bm.to_mesh(mesh)
    bm.free()
    return mesh


def _boxes(part, name: str, boxes: np.ndarray, colors: np.ndarray, material) -> list:
    """One object per box, all sharing one cube mesh; colour per object."""
    mesh = _box_mesh(f"qnav {name} cube")
    mesh.materials.append(material)
    objects = []
    for i, (box, rgba) in enumerate(zip(boxes, colors)):
        obj = bpy.data.objects.new(f"qnav {name} {i}", mesh)
        obj.location = (box[:3] + box[3:]) / 2.0
        obj.scale = box[3:] - box[:3]
        obj.color = rgba
        objects.append(_link(obj, part))
    return objects


def build_map(scene, data: dict, inflated: bool = True) -> dict:
    """Boundary wireframe, one cube per block in its colour, inflated shells (translucent)."""
    part = collection(scene, "map")
    b = data["boundary"]
    bound = bpy.data.objects.new("qnav boundary", _box_mesh("qnav boundary"))
    bound.location = (b[:3] + b[3:]) / 2.0
    bound.scale = b[3:] - b[:3]
    bound.display_type = "WIRE"
    bound.hide_render = True
    _link(bound, part)
    blocks = np.asarray(data["blocks"]).reshape(-1, 6)
    colors = np.asarray(data.get("colors", np.full((len(blocks), 3), 128.0))).reshape(-1, 3)
    rgba = np.c_[colors / 255.0, np.ones(len(colors))]
    cubes = _boxes(part, "block", blocks, rgba, _material("block", (0.5, 0.5, 0.5, 1.0), True))
    shells = []
    if inflated and len(blocks):
        margin = float(data["margin"])
        grown = np.c_[blocks[:, :3] - margin, blocks[:, 3:] + margin]
        shell = _material("inflated", (0.9, 0.5, 0.2, 0.15))
        shells = _boxes(collection(scene, "inflated"), "inflated", grown,
                        np.tile([0.9, 0.5, 0.2, 0.15], (len(grown), 1)), shell)
    return {"blocks": len(cubes), "inflated": len(shells)}


def _mesh_object(name: str, part, vertices: np.ndarray, edges: np.ndarray) -> bpy.types.Object:
    mesh = _tag(bpy.data.meshes.new(name))
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", np.ascontiguousarray(vertices, dtype=np.float32).ravel())
    mesh.edges.add(len(edges))
    mesh.edges.foreach_set("vertices", np.ascontiguousarray(edges, dtype=np.int32).ravel())
    mesh.update()
    return _link(bpy.data.objects.new(name, mesh), part)


def build_tree(scene, data: dict) -> bpy.types.Object:
    """The search tree as one mesh: a vertex per node, an edge per (parent, child)."""
    nodes = np.asarray(data["tree_nodes"], dtype=float).reshape(-1, 3)
    parents = np.asarray(data["tree_parents"]).astype(np.int64)
    child = np.flatnonzero(parents >= 0)
    edges = np.c_[parents[child], child]
    obj = _mesh_object("qnav tree", collection(scene, "tree"), nodes, edges)
    obj.data.materials.append(_material("tree", (0.55, 0.7, 1.0, 1.0)))
    obj.color = (0.55, 0.7, 1.0, 1.0)
    return obj


def _poly_curve(name: str, part, runs: list[np.ndarray], bevel: float,
                materials: list, indices: list[int] | None = None) -> bpy.types.Object:
    """One curve data-block with a poly spline per run of points (N, 3)."""
    curve = _tag(bpy.data.curves.new(name, "CURVE"))
    curve.dimensions = "3D"
    curve.bevel_depth = bevel
    for mat in materials:
        curve.materials.append(mat)
    for k, points in enumerate(runs):
        spline = curve.splines.new("POLY")
        spline.points.add(len(points) - 1)
        xyzw = np.c_[points, np.ones(len(points))].astype(np.float32)
        spline.points.foreach_set("co", xyzw.ravel())
        if indices is not None:
            spline.material_index = indices[k]
    return _link(bpy.data.objects.new(name, curve), part)


def _sphere_mesh(name: str, radius: float) -> bpy.types.Mesh:
    mesh = _tag(bpy.data.meshes.new(name))
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=12, v_segments=8, radius=radius)
    bm.to_mesh(mesh)
    bm.free()
    return mesh


def build_path(scene, data: dict, radius: float = 0.08) -> dict:
    """The planned (shortcut) path in red, its waypoints as green spheres."""
    part = collection(scene, "path")
    waypoints = np.asarray(data["waypoints"], dtype=float).reshape(-1, 3)
    _poly_curve("qnav path", part, [waypoints], 0.015, [_material("path", (0.9, 0.05, 0.05, 1))])
    sphere = _sphere_mesh("qnav waypoint", radius)
    sphere.materials.append(_material("waypoint", (0.1, 0.8, 0.1, 1.0)))
    for i, p in enumerate(waypoints):
        obj = bpy.data.objects.new(f"qnav waypoint {i}", sphere)
        obj.location = p
        _link(obj, part)
    return {"waypoints": len(waypoints)}


def speed_bins(vel: np.ndarray, bins: int = SPEED_BINS) -> np.ndarray:
    """Each sample's speed bin, 0 (slowest) to bins - 1 (fastest)."""
    speed = np.linalg.norm(vel, axis=1)
    top = max(float(speed.max()), 1e-9)
    return np.minimum((speed / top * bins).astype(int), bins - 1)


def build_trajectory(scene, data: dict) -> bpy.types.Object:
    """The desired trajectory as a smooth curve coloured by speed (a spline per speed bin run,
    each with its bin's material)."""
    pos = np.asarray(data["pos_des"], dtype=float)
    bins = speed_bins(np.asarray(data["vel_des"], dtype=float))
    breaks = np.flatnonzero(np.diff(bins)) + 1
    starts = np.r_[0, breaks]
    ends = np.r_[breaks, len(pos)]
    runs = [pos[a : min(b + 1, len(pos))] for a, b in zip(starts, ends)]
    runs_bins = [int(bins[a]) for a in starts]
    keep = [k for k, r in enumerate(runs) if len(r) >= 2]
    materials = []
    for k in range(SPEED_BINS):
        f = k / max(SPEED_BINS - 1, 1)
        materials.append(_material(f"speed {k}", (f, 0.2, 1.0 - f, 1.0)))
    return _poly_curve("qnav trajectory", collection(scene, "trajectory"),
                       [runs[k] for k in keep], 0.02, materials, [runs_bins[k] for k in keep])


def _drone_parts(parent: bpy.types.Object, part, size: float) -> list:
    """Body, four arms and four rotors, children of ``parent`` (an X layout, FLU)."""
    mat = _material("drone", (0.15, 0.15, 0.18, 1.0))
    rotor_mat = _material("rotor", (0.85, 0.85, 0.9, 0.6))
    cube = _box_mesh("qnav drone part")
    cube.materials.append(mat)
    objects = []

    def child(name, mesh, location, scale, rotation=(0.0, 0.0, 0.0)):
        obj = bpy.data.objects.new(f"qnav drone {name}", mesh)
        obj.parent = parent
        obj.location = location
        obj.scale = scale
        obj.rotation_euler = rotation
        objects.append(_link(obj, part))
        return obj

    child("body", cube, (0, 0, 0), (size * 0.35, size * 0.25, size * 0.12))
    rotor = _tag(bpy.data.meshes.new("qnav rotor"))
    bm = bmesh.new()
    bmesh.ops.create_cone(bm, cap_ends=True, segments=16, radius1=size * 0.22,
                          radius2=size * 0.22, depth=size * 0.02)
    bm.to_mesh(rotor)
    bm.free()
    rotor.materials.append(rotor_mat)
    arm = size * 0.5
    rotors = []
    for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, -1), (-1, 1))):
        angle = math.atan2(sy, sx)
        child(f"arm {k}", cube, (sx * arm / 2 / math.sqrt(2), sy * arm / 2 / math.sqrt(2), 0),
              (arm, size * 0.04, size * 0.03), (0, 0, angle))
        rotors.append(child(f"rotor {k}", rotor,
                            (sx * arm / math.sqrt(2), sy * arm / math.sqrt(2), size * 0.07),
                            (1, 1, 1)))
    return objects, rotors


def build_drone(scene, data: dict, size: float = 0.25, fps: int = FPS) -> bpy.types.Object:
    """The drone animated along the flown states (bulk keyframes at ``fps``), rotors spinning,
    and its flown path as a trail. Sets the scene's frame range and fps to the flight."""
    part = collection(scene, "drone")
    t = np.asarray(data["t"], dtype=float)
    pos = np.asarray(data["pos"], dtype=float)
    quat = np.asarray(data["quat"], dtype=float)
    duration = float(t[-1])
    frames = np.arange(1, int(math.ceil(duration * fps)) + 2)
    times = np.minimum((frames - 1) / fps, duration)
    sample = np.minimum(np.searchsorted(t, times), len(t) - 1)
    root = _link(bpy.data.objects.new("qnav drone", None), part)
    root.empty_display_size = size * 0.3
    root.rotation_mode = "QUATERNION"
    _, rotors = _drone_parts(root, part, size)
    action = _tag(bpy.data.actions.new("qnav drone flight"))
    root.animation_data_create()
    root.animation_data.action = action
    columns = [("location", i, pos[sample, i]) for i in range(3)]
    columns += [("rotation_quaternion", i, quat[sample, i]) for i in range(4)]
    for path, index, values in columns:
        keyframes(new_fcurve(action, root, path, index), frames, values)
    for k, rotor in enumerate(rotors):
        spin = _tag(bpy.data.actions.new(f"qnav rotor {k} spin"))
        rotor.animation_data_create()
        rotor.animation_data.action = spin
        direction = 1.0 if k % 2 == 0 else -1.0
        keyframes(new_fcurve(spin, rotor, "rotation_euler", 2),
                  np.array([frames[0], frames[-1]]),
                  np.array([0.0, direction * ROTOR_VISUAL_SPEED * duration]))
    trail = _poly_curve("qnav flown path", part, [pos[sample]], 0.008,
                        [_material("trail", (0.05, 0.05, 0.05, 1.0))])
    trail.hide_select = True
    scene.render.fps = fps
    scene.frame_start = int(frames[0])
    scene.frame_end = int(frames[-1])
    return root


def keyframes(fcurve, frames: np.ndarray, values: np.ndarray) -> None:
    """All keyframes of an F-curve at once, linearly interpolated."""
    points = fcurve.keyframe_points
    points.add(len(frames))
    points.foreach_set("co", np.c_[frames, values].astype(np.float32).ravel())
    linear = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value
    points.foreach_set("interpolation", np.full(len(frames), linear, dtype=np.int32))
    fcurve.update()


def _look_at(obj: bpy.types.Object, target) -> None:
    direction = Vector(target) - obj.location
    obj.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()


def build_cameras(scene, data: dict) -> dict:
    """An oblique and a top (orthographic) camera framing the whole map."""
    part = collection(scene, "cameras")
    b = np.asarray(data["boundary"], dtype=float)
    center = (b[:3] + b[3:]) / 2.0
    size = b[3:] - b[:3]
    extent = float(np.linalg.norm(size))
    cams = {}
    oblique = _tag(bpy.data.cameras.new("qnav oblique"))
    obj = _link(bpy.data.objects.new("qnav camera oblique", oblique), part)
    obj.location = center + np.array([-0.55, -0.85, 0.75]) * extent
    _look_at(obj, center)
    oblique.clip_end = extent * 10
    cams["oblique"] = obj
    top = _tag(bpy.data.cameras.new("qnav top"))
    top.type = "ORTHO"
    top.ortho_scale = float(max(size[0], size[1])) * 1.1
    top.clip_end = extent * 10
    obj = _link(bpy.data.objects.new("qnav camera top", top), part)
    obj.location = (center[0], center[1], b[5] + extent)
    cams["top"] = obj
    scene.camera = cams["oblique"]
    return cams


def build_markers(scene, start, goal, radius: float = 0.15) -> dict:
    """The start and goal as draggable spheres ("qnav start", "qnav goal")."""
    part = collection(scene, "markers")
    out = {}
    for name, point in (("start", start), ("goal", goal)):
        if point is None:
            continue
        mesh = _sphere_mesh(f"qnav {name} marker", radius)
        mesh.materials.append(_material(name, MARKERS[name]))
        obj = _link(bpy.data.objects.new(f"qnav {name}", mesh), part)
        obj.location = tuple(float(v) for v in point)
        obj.color = MARKERS[name]
        out[name] = obj
    return out


def marker_positions() -> dict:
    """Where the user left the start and goal spheres (only those that exist)."""
    return {name: tuple(obj.location) for name in MARKERS
            if (obj := bpy.data.objects.get(f"qnav {name}")) is not None}


def build_scene(scene, data: dict, *, tree: bool = True, inflated: bool = True,
                drone: bool = True) -> dict:
    """Replace qnav's scene content with the mission in ``data``; returns what it built."""
    clear(scene)
    built = build_map(scene, data, inflated=inflated)
    if tree and "tree_nodes" in data:
        built["tree_edges"] = len(build_tree(scene, data).data.edges)
    if "waypoints" in data:
        built.update(build_path(scene, data))
    if "pos_des" in data:
        build_trajectory(scene, data)
    if drone and "pos" in data:
        build_drone(scene, data)
    build_cameras(scene, data)
    if data.get("start") is not None:
        build_markers(scene, data.get("start"), data.get("goal"))
    if hasattr(scene.display, "shading"):
        scene.display.shading.color_type = "OBJECT"
    return built
