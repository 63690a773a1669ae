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

from qnav_core.geometry import polyline_corners

from .compat import new_fcurve

COLLECTION = "qnav"
PARTS = ("map", "inflated", "tree", "path", "trajectory", "drone", "cameras", "markers")
"""Sub-collections of ``qnav``: renders show a figure by hiding the others."""
MARKERS = {"start": (0.9, 0.1, 0.1, 1.0), "goal": (0.1, 0.8, 0.1, 1.0)}
"""Start in red, goal in green: spheres the user may drag, read back before planning."""
TAG = "qnav"
FPS = 30
SPEED_BINS = 8
"""The trajectory is coloured by speed in this many bins, blue (slow) to red (fast)."""
ROTOR_VISUAL_SPEED = 25.0
"""rad/s of the drawn rotors: the real 2,000 rad/s would alias to stillness at 30 fps."""
DRONE_DRAWN_SIZE_M = 0.25
"""The drawn drone's span on small maps (about a Tello's 0.1 m frame with its props, made
visible); on maps over 15 m across it grows with the map, doubled, so that it still shows in a
whole-map view (0.48 m on the 30 m forest)."""
REFERENCE_EXTENT_M = 30.0
"""Lines, spheres and the drone are drawn at sizes chosen for a map this big (the forest's
diagonal), scaled with the map's diagonal so that they stay visible in a render of any map."""


def drawing_scale(boundary) -> float:
    """The factor every drawn size is multiplied by: the map's diagonal over 30 m."""
    b = np.asarray(boundary, dtype=float)
    return float(np.linalg.norm(b[3:] - b[:3])) / REFERENCE_EXTENT_M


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
    name = f"{COLLECTION} {part}"
    sub = bpy.data.collections.get(name)
    if sub is None:
        sub = tag(bpy.data.collections.new(name))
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
    # Data first, then the materials and actions it used (they lose their users once it is gone).
    for kinds in (("meshes", "curves", "cameras", "lights", "worlds"), ("materials", "actions")):
        leftovers = [block for kind in kinds for block in getattr(bpy.data, kind)
                     if block.get(TAG) and block.users == 0]
        if leftovers:
            bpy.data.batch_remove(leftovers)


def _material(name: str, rgba) -> bpy.types.Material:
    """A tagged material of one colour: its viewport colour (Workbench) and its node colour
    (Cycles, EEVEE)."""
    full = f"qnav {name}"
    mat = bpy.data.materials.get(full)
    if mat is not None and mat.get(TAG):
        return mat
    mat = tag(bpy.data.materials.new(full))
    mat.diffuse_color = rgba
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    bsdf = nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = rgba
        if "Alpha" in bsdf.inputs:
            bsdf.inputs["Alpha"].default_value = rgba[3]
    if rgba[3] < 1.0 and hasattr(mat, "blend_method"):
        mat.blend_method = "BLEND"
    return mat


def _link(obj: bpy.types.Object, part: bpy.types.Collection) -> bpy.types.Object:
    part.objects.link(obj)
    return obj


def _box_mesh(name: str) -> bpy.types.Mesh:
    """A unit cube centred on the origin (8 vertices, 6 faces): scaled per block."""
    mesh = tag(bpy.data.meshes.new(name))
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bm.to_mesh(mesh)
    bm.free()
    return mesh


def _boxes(part, name: str, boxes: np.ndarray, colors: np.ndarray) -> list:
    """One object per box; boxes of one colour share one cube mesh and its material (so the
    colour shows in Workbench's material mode, Cycles and EEVEE alike)."""
    meshes: dict = {}
    objects = []
    for i, (box, rgba) in enumerate(zip(boxes, colors)):
        key = tuple(round(float(c), 3) for c in rgba)
        mesh = meshes.get(key)
        if mesh is None:
            mesh = meshes[key] = _box_mesh(f"qnav {name} cube {len(meshes)}")
            label = " ".join(f"{c:.3f}" for c in key)
            mesh.materials.append(_material(f"{name} {label}", key))
        obj = bpy.data.objects.new(f"qnav {name} {i}", mesh)
        obj.location = (box[:3] + box[3:]) / 2.0
        obj.scale = box[3:] - box[:3]
        obj.color = rgba
        objects.append(_link(obj, part))
    return objects


GROUND_RGBA = (0.82, 0.82, 0.8, 1.0)
INFLATED_RGBA = (0.95, 0.55, 0.15, 0.25)


def build_map(scene, data: dict, inflated: bool = True) -> dict:
    """Boundary wireframe, a ground plane (renders only), one cube per block in its colour,
    inflated shells (translucent orange)."""
    part = collection(scene, "map")
    b = np.asarray(data["boundary"], dtype=float)
    bound = bpy.data.objects.new("qnav boundary", _box_mesh("qnav boundary"))
    bound.location = (b[:3] + b[3:]) / 2.0
    bound.scale = b[3:] - b[:3]
    bound.display_type = "WIRE"
    bound.hide_render = True
    _link(bound, part)
    ground_mesh = _box_mesh("qnav ground")
    ground_mesh.materials.append(_material("ground", GROUND_RGBA))
    ground = _link(bpy.data.objects.new("qnav ground", ground_mesh), part)
    thickness = 0.01 * drawing_scale(b)
    ground.location = ((b[0] + b[3]) / 2, (b[1] + b[4]) / 2, b[2] - thickness / 2 - 1e-3)
    ground.scale = (b[3] - b[0], b[4] - b[1], thickness)
    ground.hide_viewport = True  # in the viewport it would hide what sits on the floor
    ground.hide_select = True
    blocks = np.asarray(data["blocks"]).reshape(-1, 6)
    colors = np.asarray(data.get("colors", np.full((len(blocks), 3), 128.0))).reshape(-1, 3)
    rgba = np.c_[colors / 255.0, np.ones(len(colors))]
    cubes = _boxes(part, "block", blocks, rgba)
    shells = []
    if inflated and len(blocks):
        margin = float(data["margin"])
        grown = np.c_[blocks[:, :3] - margin, blocks[:, 3:] + margin]
        shells = _boxes(collection(scene, "inflated"), "inflated", grown,
                        np.tile(INFLATED_RGBA, (len(grown), 1)))
    return {"blocks": len(cubes), "inflated": len(shells)}


def tree_chains(parents: np.ndarray) -> list[np.ndarray]:
    """The tree's edges as chains of node indices (root side first), each edge in exactly one
    chain: one chain per leaf, walking up until the root or an edge already drawn. A handful of
    long splines draw much faster than one spline per edge."""
    parents = np.asarray(parents).astype(np.int64)
    has_child = np.zeros(len(parents), dtype=bool)
    has_child[parents[parents >= 0]] = True
    drawn = np.zeros(len(parents), dtype=bool)
    up = parents.tolist()
    chains = []
    for leaf in np.flatnonzero(~has_child).tolist() + np.flatnonzero(has_child).tolist():
        chain = [leaf]
        node = leaf
        while up[node] >= 0 and not drawn[node]:
            drawn[node] = True
            node = up[node]
            chain.append(node)
        if len(chain) >= 2:
            chains.append(np.array(chain[::-1]))
    return chains


TREE_RGBA = (0.35, 0.55, 0.95, 1.0)


def build_tree(scene, data: dict) -> bpy.types.Object:
    """The search tree as one curve of thin tubes (loose mesh edges would not render): a spline
    per chain of (parent, child) edges."""
    nodes = np.asarray(data["tree_nodes"], dtype=float).reshape(-1, 3)
    chains = tree_chains(data["tree_parents"])
    radius = 0.012 * drawing_scale(data["boundary"])
    obj = _poly_curve("qnav tree", collection(scene, "tree"), [nodes[c] for c in chains], radius,
                      [_material("tree", TREE_RGBA)])
    obj.data.bevel_resolution = 0
    obj.color = TREE_RGBA
    return obj


def _poly_curve(name: str, part, runs: list[np.ndarray], bevel: float,
                materials: list, indices: list[int] | None = None) -> bpy.types.Object:
    """One curve data-block with a poly spline per run of points (N, 3)."""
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
        xyzw = np.c_[points, np.ones(len(points))].astype(np.float32)
        spline.points.foreach_set("co", xyzw.ravel())
        if indices is not None:
            spline.material_index = indices[k]
    return _link(bpy.data.objects.new(name, curve), part)


def _sphere_mesh(name: str, radius: float) -> bpy.types.Mesh:
    mesh = tag(bpy.data.meshes.new(name))
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=12, v_segments=8, radius=radius)
    bm.to_mesh(mesh)
    bm.free()
    return mesh


def build_path(scene, data: dict) -> dict:
    """The planned (shortcut) path in red, its corners as green spheres."""
    part = collection(scene, "path")
    waypoints = np.asarray(data["waypoints"], dtype=float).reshape(-1, 3)
    scale = drawing_scale(data["boundary"])
    _poly_curve("qnav path", part, [waypoints], 0.03 * scale,
                [_material("path", (0.9, 0.05, 0.05, 1))])
    sphere = _sphere_mesh("qnav waypoint", 0.1 * scale)
    # Spheres at the path's corners only: the trajectory's extra waypoints on straight legs
    # (split long legs, repairs) would bead the line.
    waypoints = waypoints[polyline_corners(waypoints)]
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
                       [runs[k] for k in keep], 0.035 * drawing_scale(data["boundary"]),
                       materials, [runs_bins[k] for k in keep])


def _drone_parts(parent: bpy.types.Object, part, size: float) -> tuple[list, list]:
    """Body, four arms and four rotors, children of ``parent`` (an X layout, FLU)."""
    mat = _material("drone", (0.15, 0.15, 0.18, 1.0))
    rotor_mat = _material("rotor", (0.85, 0.85, 0.9, 0.6))
    cube = _box_mesh("qnav drone part")
    cube.materials.append(mat)
    objects = []

    def child(name, mesh, location, scale, rotation=(0.0, 0.0, 0.0)) -> bpy.types.Object:
        obj = bpy.data.objects.new(f"qnav drone {name}", mesh)
        obj.parent = parent
        obj.location = location
        obj.scale = scale
        obj.rotation_euler = rotation
        objects.append(_link(obj, part))
        return obj

    child("body", cube, (0, 0, 0), (size * 0.35, size * 0.25, size * 0.12))
    rotor = tag(bpy.data.meshes.new("qnav rotor"))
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


def flight_frames(t: np.ndarray, fps: int, speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Frame numbers (from 1), and for each the index of the flown state it shows (the first at
    or after its time), at ``speed`` x real pace; ``t`` are the states' times."""
    duration = float(t[-1])
    frames = np.arange(1, int(math.ceil(duration * fps / speed)) + 2)
    times = np.minimum((frames - 1) * speed / fps, duration)
    return frames, np.minimum(np.searchsorted(t, times), len(t) - 1)


def build_drone(scene, data: dict, size: float | None = None, fps: int = FPS,
                speed: float = 1.0) -> bpy.types.Object:
    """The drone animated along the flown states (bulk keyframes at ``fps``, ``speed`` x real
    pace), rotors spinning, and its flown path as a trail. Sets the scene's frame range and fps.
    ``size`` (m, default ``DRONE_DRAWN_SIZE_M`` grown with the map) is the drawn size only."""
    part = collection(scene, "drone")
    scale = drawing_scale(data["boundary"])
    size = DRONE_DRAWN_SIZE_M * max(1.0, 2.0 * scale) if size is None else size
    t = np.asarray(data["t"], dtype=float)
    pos = np.asarray(data["pos"], dtype=float)
    quat = np.asarray(data["quat"], dtype=float)
    duration = float(t[-1])
    frames, sample = flight_frames(t, fps, speed)
    root = _link(bpy.data.objects.new("qnav drone", None), part)
    root.empty_display_size = size * 0.3
    root.rotation_mode = "QUATERNION"
    _, rotors = _drone_parts(root, part, size)
    action = tag(bpy.data.actions.new("qnav drone flight"))
    root.animation_data_create()
    root.animation_data.action = action
    columns = [("location", i, pos[sample, i]) for i in range(3)]
    columns += [("rotation_quaternion", i, quat[sample, i]) for i in range(4)]
    for path, index, values in columns:
        keyframes(new_fcurve(action, root, path, index), frames, values)
    for k, rotor in enumerate(rotors):
        spin = tag(bpy.data.actions.new(f"qnav rotor {k} spin"))
        rotor.animation_data_create()
        rotor.animation_data.action = spin
        direction = 1.0 if k % 2 == 0 else -1.0
        keyframes(new_fcurve(spin, rotor, "rotation_euler", 2),
                  np.array([frames[0], frames[-1]]),
                  np.array([0.0, direction * ROTOR_VISUAL_SPEED * duration / speed]))
    trail = _poly_curve("qnav flown path", part, [pos[sample]], 0.025 * scale,
                        [_material("trail", (0.05, 0.05, 0.05, 1.0))])
    trail.hide_select = True
    # The trail grows with the drone: its points are one per frame, so the drawn fraction of
    # the spline rises linearly with the frame.
    trail.data.bevel_factor_mapping_end = "SEGMENTS"
    keyframes(new_fcurve(trail_action(trail), trail.data, "bevel_factor_end", 0),
              np.array([frames[0], frames[-1]]), np.array([0.0, 1.0]))
    scene.render.fps = fps
    scene.render.fps_base = 1.0
    scene.frame_start = int(frames[0])
    scene.frame_end = int(frames[-1])
    return root


def trail_action(trail: bpy.types.Object) -> bpy.types.Action:
    """The (tagged) action animating the trail curve's data."""
    action = tag(bpy.data.actions.new("qnav trail growth"))
    trail.data.animation_data_create()
    trail.data.animation_data.action = action
    return action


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


OBLIQUE_DIRECTION = (-0.55, -0.85, 0.75)
"""Where the oblique camera looks from (towards the map's centre): south-west and above."""
FRAMING_PAD = 1.06
"""Cameras frame the map's boundary grown by this factor about its centre."""


def _corners(boundary) -> np.ndarray:
    b = np.array(boundary, dtype=float)
    top = _content_top()
    if top is not None:  # a tall empty sky above the content would only shrink it
        b[5] = min(b[5], max(top, b[2] + 1e-3))
    center = (b[:3] + b[3:]) / 2.0
    corners = np.array([[x, y, z] for x in b[0::3] for y in b[1::3] for z in b[2::3]])
    return center + (corners - center) * FRAMING_PAD


def _content_top() -> float | None:
    """The highest point of what qnav drew (blocks, path, flight), or None before anything."""
    root = bpy.data.collections.get(COLLECTION)
    if root is None:
        return None
    tops = [(obj.matrix_world @ Vector(corner)).z for sub in root.children
            if sub.name != f"{COLLECTION} cameras" for obj in sub.objects
            if obj.type in {"MESH", "CURVE"} and not obj.name.startswith("qnav boundary")
            for corner in obj.bound_box]
    return max(tops) if tops else None


def fit_cameras(scene, boundary) -> None:
    """Frame the boundary in the oblique and top cameras for the scene's current resolution
    (call again after changing it)."""
    coords = _corners(boundary).ravel().tolist()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for name in ("oblique", "top"):
        obj = bpy.data.objects.get(f"qnav camera {name}")
        if obj is None:
            continue
        location, ortho_scale = obj.camera_fit_coords(depsgraph, coords)
        if obj.data.type == "ORTHO":
            obj.data.ortho_scale = ortho_scale
            obj.location.x, obj.location.y = location.x, location.y
        else:
            obj.location = location


def build_cameras(scene, data: dict) -> dict:
    """An oblique and a top (orthographic) camera framing the whole map."""
    part = collection(scene, "cameras")
    b = np.asarray(data["boundary"], dtype=float)
    center = (b[:3] + b[3:]) / 2.0
    extent = float(np.linalg.norm(b[3:] - b[:3]))
    cams = {}
    oblique = tag(bpy.data.cameras.new("qnav oblique"))
    obj = _link(bpy.data.objects.new("qnav camera oblique", oblique), part)
    obj.location = center + np.array(OBLIQUE_DIRECTION) * extent
    _look_at(obj, center)
    oblique.clip_start = 0.01 * drawing_scale(b)
    oblique.clip_end = extent * 10
    cams["oblique"] = obj
    top = tag(bpy.data.cameras.new("qnav top"))
    top.type = "ORTHO"
    top.clip_end = extent * 10
    obj = _link(bpy.data.objects.new("qnav camera top", top), part)
    obj.location = (center[0], center[1], b[5] + extent)
    cams["top"] = obj
    scene.camera = cams["oblique"]
    fit_cameras(scene, b)
    return cams


CHASE_BACK_M = 2.5
CHASE_UP_M = 1.2
"""The chase camera rides this far behind (along the smoothed heading) and above the drone,
both scaled with the map's drawing scale when that is above 1."""


def build_chase_camera(scene, data: dict, fps: int = FPS, speed: float = 1.0) -> bpy.types.Object:
    """A camera following the drone from behind, looking at it: its heading is the flown
    horizontal velocity smoothed over about a second, held while the drone hovers."""
    part = collection(scene, "cameras")
    t = np.asarray(data["t"], dtype=float)
    pos = np.asarray(data["pos"], dtype=float)
    frames, sample = flight_frames(t, fps, speed)
    at = pos[sample]
    window = max(int(round(fps / speed)), 1)
    velocity = np.gradient(at, axis=0) if len(at) > 1 else np.zeros_like(at)
    kernel = np.ones(window) / window
    heading = np.stack([np.convolve(velocity[:, i], kernel, mode="same") for i in (0, 1)], axis=1)
    norm = np.linalg.norm(heading, axis=1)
    moving = norm > 1e-6 * speed
    if not moving.any():
        heading[:] = (1.0, 0.0)
    else:
        last = np.maximum.accumulate(np.where(moving, np.arange(len(at)), -1))
        last[last < 0] = np.flatnonzero(moving)[0]
        heading = heading[last] / norm[last][:, None]
    scale = max(drawing_scale(data["boundary"]), 1.0)
    cam_pos = at - np.c_[heading, np.zeros(len(at))] * CHASE_BACK_M * scale
    cam_pos[:, 2] += CHASE_UP_M * scale
    camera = tag(bpy.data.cameras.new("qnav chase"))
    camera.lens = 30.0
    camera.clip_start = 0.01
    camera.clip_end = float(np.linalg.norm(np.ptp(np.asarray(data["boundary"]).reshape(2, 3), axis=0))) * 10
    obj = _link(bpy.data.objects.new("qnav camera chase", camera), part)
    action = tag(bpy.data.actions.new("qnav chase camera"))
    obj.animation_data_create()
    obj.animation_data.action = action
    for i in range(3):
        keyframes(new_fcurve(action, obj, "location", i), frames, cam_pos[:, i])
    track = obj.constraints.new("TRACK_TO")
    track.target = bpy.data.objects.get("qnav drone")
    track.track_axis = "TRACK_NEGATIVE_Z"
    track.up_axis = "UP_Y"
    return obj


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
                drone: bool = True, fps: int = FPS, speed: float = 1.0) -> dict:
    """Replace qnav's scene content with the mission in ``data``; returns what it built."""
    clear(scene)
    built = build_map(scene, data, inflated=inflated)
    if tree and "tree_nodes" in data:
        splines = build_tree(scene, data).data.splines
        built["tree_edges"] = sum(len(spline.points) - 1 for spline in splines)
    if len(data.get("waypoints", ())) >= 2:
        built.update(build_path(scene, data))
    if "pos_des" in data:
        build_trajectory(scene, data)
    if drone and "pos" in data:
        build_drone(scene, data, fps=fps, speed=speed)
    build_cameras(scene, data)
    if data.get("start") is not None:
        build_markers(scene, data.get("start"), data.get("goal"))
    if hasattr(scene.display, "shading"):
        scene.display.shading.color_type = "MATERIAL"
    return built
