"""The drone: a small X quadrotor animated along the flown states, rotors spinning, a bright
ring round it that is drawn in front of everything (so that it is seen at any map size and
through the buildings that hide it), and its flown path as a trail that grows behind it."""

from __future__ import annotations

import math

import bmesh
import bpy
import numpy as np

from qnav_core.scene.drawing import FPS, Arrays, drone_size, flight_frames
from qnav_core.scene.legibility import (
    MARKER_RGBA,
    MARKER_TUBE,
    TRAIL_RADIUS,
    TRAIL_RGBA,
    diagonal,
    marker_radius,
)

from .. import names
from ..compat import clear_keyframes, fcurve
from ..names import of_drone
from .bpyutil import (
    animate,
    box_mesh,
    clear,
    collection,
    keyframes,
    link,
    material,
    poly_curve,
    ring_mesh,
    tag,
)
from .look import DroneLook

ROTOR_VISUAL_SPEED = 25.0
"""rad/s of the drawn rotors: the real 2,000 rad/s would alias to stillness at 30 fps."""
DRONE_RGBA = (0.15, 0.15, 0.18, 1.0)
ROTOR_RGBA = (0.85, 0.85, 0.9, 0.6)
MARKER = "qnav drone marker"
"""The marker ring's object (in the drone's collection: the Drone toggle hides it too)."""


def _drone_parts(parent: bpy.types.Object, part: bpy.types.Collection,
                 size: float, look: DroneLook | None = None) -> tuple[list, list]:
    """Body, four arms and four rotors, children of ``parent`` (an X layout, FLU: x forward,
    y left, z up), ``size`` (m) across; a team drone's (``look``) body and arms in its
    colour."""
    mat = (material("drone", DRONE_RGBA) if look is None
           else material(of_drone("drone", look.name), look.rgba))
    rotor_mat = material("rotor", ROTOR_RGBA)
    cube = box_mesh(_named("qnav drone part", look))
    cube.materials.append(mat)
    objects = []

    def child(name, mesh, location, scale, rotation=(0.0, 0.0, 0.0)) -> bpy.types.Object:
        obj = bpy.data.objects.new(_named(f"qnav drone {name}", look), mesh)
        obj.parent = parent
        obj.location = location
        obj.scale = scale
        obj.rotation_euler = rotation
        objects.append(link(obj, part))
        return obj

    child("body", cube, (0, 0, 0), (size * 0.35, size * 0.25, size * 0.12))
    rotor = tag(bpy.data.meshes.new(_named("qnav rotor", look)))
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


def build_marker(part: bpy.types.Collection, root: bpy.types.Object,
                 radius: float, look: DroneLook | None = None) -> bpy.types.Object:
    """A level yellow ring (a team drone's in its colour) of ``radius`` (m) round the drone: it
    follows the drone's position (not its attitude, so it stays level) and is drawn in front of
    every other object, in the viewport and in Workbench renders alike."""
    rgba = MARKER_RGBA if look is None else look.rgba
    mesh = ring_mesh(_named(MARKER, look), radius, MARKER_TUBE * radius)
    mesh.materials.append(material(_named("drone marker", look), rgba))
    ring = link(bpy.data.objects.new(_named(MARKER, look), mesh), part)
    ring.color = rgba
    ring.show_in_front = True
    ring.hide_select = True  # a click picks the drone, not its halo
    follow = ring.constraints.new("COPY_LOCATION")
    follow.target = root
    return ring


def build_drone(scene: bpy.types.Scene, data: Arrays, size: float | None = None, fps: int = FPS,
                speed: float = 1.0, look: DroneLook | None = None) -> bpy.types.Object:
    """The drone animated along the flown states (bulk keyframes at ``fps``, ``speed`` x real
    pace), rotors spinning, its marker ring, and its flown path as a trail. Sets the scene's
    frame range and fps. ``size`` (m, default ``drone_size``: grown with the map) is the drawn
    body's size only; the ring and the trail scale with the map's diagonal. A team drone
    (``look``) is drawn in its colour into its own collection, its root and trail carrying its
    name (``names.DRONE_NAME``)."""
    part = collection(scene, "drone") if look is None else look.part("drone")
    size_of_map = diagonal(data["boundary"])
    size = drone_size(data["boundary"]) if size is None else size
    t = np.asarray(data["t"], dtype=float)
    pos = np.asarray(data["pos"], dtype=float)
    quat = np.asarray(data["quat"], dtype=float)
    duration = float(t[-1])
    frames, sample = flight_frames(t, fps, speed)
    root = link(bpy.data.objects.new(_named(names.DRONE, look), None), part)
    root[names.DRAWN_FOR] = [float(v) for v in data["boundary"]] + [float(size)]
    root.empty_display_size = size * 0.3
    root.rotation_mode = "QUATERNION"
    _, rotors = _drone_parts(root, part, size, look)
    ring = build_marker(part, root, marker_radius(data["boundary"], size), look)
    action = animate(root, _named("qnav drone flight", look))
    columns = [("location", i, pos[sample, i]) for i in range(3)]
    columns += [("rotation_quaternion", i, quat[sample, i]) for i in range(4)]
    for path, index, values in columns:
        keyframes(fcurve(action, root, path, index), frames, values)
    for k, rotor in enumerate(rotors):
        spin = animate(rotor, _named(f"qnav rotor {k} spin", look))
        direction = 1.0 if k % 2 == 0 else -1.0
        keyframes(fcurve(spin, rotor, "rotation_euler", 2),
                  np.array([frames[0], frames[-1]]),
                  np.array([0.0, direction * ROTOR_VISUAL_SPEED * duration / speed]))
    trail_rgba = TRAIL_RGBA if look is None else look.rgba
    trail = poly_curve(_named(names.TRAIL, look), part, [pos[sample]], TRAIL_RADIUS * size_of_map,
                       [material(_named("trail", look), trail_rgba)])
    trail.color = trail_rgba
    trail.hide_select = True
    if look is not None:
        for obj in (root, trail, ring):
            obj[names.DRONE_NAME], obj[names.ORDER] = look.name, look.index
        trail[names.ROLE], ring[names.ROLE] = names.ROLE_TRAIL, names.ROLE_RING
    # The trail grows with the drone: its points are one per frame, so the drawn fraction of
    # the spline rises linearly with the frame.
    trail.data.bevel_factor_mapping_end = "SEGMENTS"
    keyframes(fcurve(trail_action(trail), trail.data, "bevel_factor_end", 0),
              np.array([frames[0], frames[-1]]), np.array([0.0, 1.0]))
    scene.render.fps = fps
    scene.render.fps_base = 1.0
    scene.frame_start = int(frames[0])
    scene.frame_end = int(frames[-1])
    return root


def update_drone(scene: bpy.types.Scene, data: Arrays, fps: int = FPS,
                 speed: float = 1.0) -> bpy.types.Object:
    """The single drone flying ``data``'s flight: its objects of the last drawing, their
    animations replaced in place (the same objects, actions and F-curves, the keyframes
    rewritten in bulk, the trail's points too), so that a re-plan makes no data-blocks. Drawn
    anew (``build_drone``) where there is none yet, or it was drawn for another boundary
    (its size and ring follow the map's)."""
    root = bpy.data.objects.get(names.DRONE)
    trail = bpy.data.objects.get(names.TRAIL)
    if not _reusable(root, trail, data):
        if root is not None or trail is not None:  # another map's drone: drawn anew
            clear(scene, keep=tuple(p for p in names.PARTS if p != "drone"))
        return build_drone(scene, data, fps=fps, speed=speed)
    t = np.asarray(data["t"], dtype=float)
    pos = np.asarray(data["pos"], dtype=float)
    quat = np.asarray(data["quat"], dtype=float)
    frames, sample = flight_frames(t, fps, speed)
    action = root.animation_data.action
    columns = [("location", i, pos[sample, i]) for i in range(3)]
    columns += [("rotation_quaternion", i, quat[sample, i]) for i in range(4)]
    for path, index, values in columns:
        _rekey(fcurve(action, root, path, index), frames, values)
    ends = np.array([frames[0], frames[-1]])
    for rotor in root.children:
        k = int(rotor.name.rsplit(" ", 1)[-1]) if rotor.name.startswith("qnav drone rotor") else -1
        if k < 0 or rotor.animation_data is None or rotor.animation_data.action is None:
            continue
        turn = (1.0 if k % 2 == 0 else -1.0) * ROTOR_VISUAL_SPEED * float(t[-1]) / speed
        _rekey(fcurve(rotor.animation_data.action, rotor, "rotation_euler", 2), ends,
               np.array([0.0, turn]))
    _retrace(trail.data, pos[sample])
    _rekey(fcurve(trail.data.animation_data.action, trail.data, "bevel_factor_end", 0), ends,
           np.array([0.0, 1.0]))
    scene.render.fps, scene.render.fps_base = fps, 1.0
    scene.frame_start, scene.frame_end = int(frames[0]), int(frames[-1])
    return root


def _reusable(root, trail, data: Arrays) -> bool:
    """Whether the scene's drone can fly ``data`` in place: all of it there (root and trail
    animated, a trail curve), drawn for this boundary and size."""
    if root is None or trail is None or trail.type != "CURVE":
        return False
    if any(block.animation_data is None or block.animation_data.action is None
           for block in (root, trail.data)):
        return False
    drawn_for = [float(v) for v in data["boundary"]] + [float(drone_size(data["boundary"]))]
    return list(root.get(names.DRAWN_FOR, [])) == drawn_for


def _rekey(curve: bpy.types.FCurve, frames: np.ndarray, values: np.ndarray) -> None:
    """Replace every keyframe of ``curve`` by (frames, values), linear."""
    clear_keyframes(curve)
    keyframes(curve, frames, values)


def _retrace(curve: bpy.types.Curve, points: np.ndarray) -> None:
    """The trail curve's one spline through ``points``: the same spline where the count is
    unchanged, else a new spline in the same curve."""
    spline = curve.splines[0] if len(curve.splines) == 1 else None
    if spline is None or len(spline.points) != len(points):
        curve.splines.clear()
        spline = curve.splines.new("POLY")
        spline.points.add(len(points) - 1)
    xyzw = np.ones((len(points), 4), dtype=np.float32)
    xyzw[:, :3] = points
    spline.points.foreach_set("co", xyzw.ravel())
    curve.update_tag()


def trail_action(trail: bpy.types.Object) -> bpy.types.Action:
    """The (tagged) action animating the trail curve's data."""
    return animate(trail.data, "qnav trail growth")


def _named(base: str, look: DroneLook | None) -> str:
    """The single drone's name for a thing, or a team drone's own (``qnav drone cf1``)."""
    return base if look is None else of_drone(base, look.name)
