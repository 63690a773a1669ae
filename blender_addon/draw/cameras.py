"""The cameras: an oblique and a top (orthographic) one framing the whole map, a chase camera
following the drone, and a following camera of held oblique shots (``qnav_core.scene.follow``)."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Vector

from qnav_core.scene.drawing import FPS, Arrays, chase_camera_path, drawing_scale, framing_corners
from qnav_core.scene.follow import FOLLOW_LENS_MM, SENSOR_MM, follow_shots

from .. import names
from ..compat import fcurve
from .bpyutil import COLLECTION, animate, collection, keyframes, link, read_all, tag, world_matrices

OBLIQUE_DIRECTION = (-0.55, -0.85, 0.75)
"""Where the oblique camera looks from (towards the map's centre): south-west and above."""
CHASE_LENS_MM = 30.0
"""A wide lens, so that the chase camera sees the obstacles around the drone."""


def _look_at(obj: bpy.types.Object, target) -> None:
    direction = Vector(target) - obj.location
    obj.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()


def _content_top() -> float | None:
    """The highest point of what qnav drew (blocks, path, flight), or None before anything.
    Each collection's boxes and matrices are read in one call (corner by corner, the city's
    blocks took 16 ms of each re-plan)."""
    root = bpy.data.collections.get(COLLECTION)
    if root is None:
        return None
    tops = []
    for sub in root.children_recursive:
        objects = sub.objects
        if sub.name == names.part_collection("cameras") or not len(objects):
            continue
        drawn = [obj.type in {"MESH", "CURVE"} and not obj.name.startswith(names.BOUNDARY)
                 for obj in objects]
        if not any(drawn):
            continue
        corners = read_all(objects, "bound_box", 24).reshape(-1, 8, 3)[drawn].astype(float)
        matrices = world_matrices(objects)[drawn].astype(float)
        heights = corners @ matrices[:, 2, :3, None] + matrices[:, 2, 3, None, None]
        tops.append(float(heights.max()))
    return max(tops) if tops else None


FITTED = "qnav_fitted"
"""Custom property of a fitted camera: what it was fitted to (``_stamp``)."""
FITS = "qnav_camera_fits"
"""Custom property of the scene: per still camera, the last fit's ``_stamp`` and its answer
(location, orthographic scale), so that a camera made again the same way (each Plan & Fly makes
its cameras anew) takes the answer without a fit."""


def _stamp(scene: bpy.types.Scene, obj: bpy.types.Object, coords: list[float]) -> list[float]:
    """Everything a fit's answer depends on: the points, the render's shape, the camera's
    orientation and optics."""
    render, camera = scene.render, obj.data
    return [*coords, render.resolution_x, render.resolution_y, render.pixel_aspect_x,
            render.pixel_aspect_y, *obj.rotation_euler, camera.lens, camera.sensor_width,
            camera.sensor_height, camera.shift_x, camera.shift_y, float(camera.type == "ORTHO"),
            float(("AUTO", "HORIZONTAL", "VERTICAL").index(camera.sensor_fit))]


def fit_cameras(scene: bpy.types.Scene, boundary, *, unless_fitted: bool = False) -> None:
    """Frame the boundary in the oblique and top cameras for the scene's current resolution
    (call again after changing it). ``unless_fitted``: leave a camera alone that was fitted to
    the same corners and resolution (a re-plan after each edit: a fit evaluates the whole
    scene, 0.1-0.25 s on the city, and would move the camera for nothing). A camera made anew
    as the last one fitted (``FITS``) takes that fit's answer."""
    coords = framing_corners(boundary, _content_top()).ravel().tolist()
    depsgraph = None
    fits, fitted = dict(scene.get(FITS, {})), False
    for name in ("oblique", "top"):
        obj = bpy.data.objects.get(names.camera(name))
        if obj is None:
            continue
        stamp = _stamp(scene, obj, coords)
        if unless_fitted and list(obj.get(FITTED, ())) == stamp:
            continue
        obj[FITTED] = stamp
        known = list(fits.get(name, ()))
        if known[:-4] == stamp:
            location, ortho_scale = Vector(known[-4:-1]), known[-1]
        else:
            depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
            location, ortho_scale = obj.camera_fit_coords(depsgraph, coords)
            fits[name], fitted = [*stamp, *location, ortho_scale], True
        if obj.data.type == "ORTHO":
            obj.data.ortho_scale = ortho_scale
            obj.location.x, obj.location.y = location.x, location.y
        else:
            obj.location = location
    if fitted:  # a write tags the scene for the depsgraph: none when nothing new was fitted
        scene[FITS] = fits


def build_cameras(scene: bpy.types.Scene, data: Arrays) -> dict[str, bpy.types.Object]:
    """An oblique and a top (orthographic) camera framing the whole map; the oblique one
    becomes the scene's camera."""
    part = collection(scene, "cameras")
    b = np.asarray(data["boundary"], dtype=float)
    center = (b[:3] + b[3:]) / 2.0
    extent = float(np.linalg.norm(b[3:] - b[:3]))
    cams = {}
    oblique = tag(bpy.data.cameras.new("qnav oblique"))
    obj = link(bpy.data.objects.new(names.camera("oblique"), oblique), part)
    obj.location = center + np.array(OBLIQUE_DIRECTION) * extent
    _look_at(obj, center)
    oblique.clip_start = 0.01 * drawing_scale(b)
    oblique.clip_end = extent * 10
    cams["oblique"] = obj
    top = tag(bpy.data.cameras.new("qnav top"))
    top.type = "ORTHO"
    top.clip_end = extent * 10
    obj = link(bpy.data.objects.new(names.camera("top"), top), part)
    obj.location = (center[0], center[1], b[5] + extent)
    cams["top"] = obj
    scene.camera = cams["oblique"]
    fit_cameras(scene, b)
    return cams


def build_chase_camera(scene: bpy.types.Scene, data: Arrays, fps: int = FPS,
                       speed: float = 1.0) -> bpy.types.Object:
    """A camera following the drone from behind, looking at it (build the drone first): its
    heading is the flown horizontal velocity smoothed over about a second, held while the drone
    hovers."""
    part = collection(scene, "cameras")
    t = np.asarray(data["t"], dtype=float)
    pos = np.asarray(data["pos"], dtype=float)
    frames, cam_pos = chase_camera_path(t, pos, data["boundary"], fps, speed)
    camera = tag(bpy.data.cameras.new("qnav chase"))
    camera.lens = CHASE_LENS_MM
    camera.clip_start = 0.01
    diagonal = float(np.linalg.norm(np.ptp(np.asarray(data["boundary"]).reshape(2, 3), axis=0)))
    camera.clip_end = diagonal * 10
    obj = link(bpy.data.objects.new(names.camera("chase"), camera), part)
    action = animate(obj, "qnav chase camera")
    for i in range(3):
        keyframes(fcurve(action, obj, "location", i), frames, cam_pos[:, i])
    track = obj.constraints.new("TRACK_TO")
    track.target = bpy.data.objects.get(names.DRONE)
    track.track_axis = "TRACK_NEGATIVE_Z"
    track.up_axis = "UP_Y"
    return obj


def build_follow_camera(scene: bpy.types.Scene, data: Arrays, size: tuple[int, int],
                        fps: int = FPS, speed: float = 1.0) -> bpy.types.Object:
    """The following camera (``names.camera("follow")``): one held oblique shot while the drone
    crosses it, then a cut to the next (location and rotation keyed with constant
    interpolation), framed for a video of ``size`` (w, h) pixels."""
    part = collection(scene, "cameras")
    shots = follow_shots(data["t"], data["pos"], data["vel"], size, fps, speed)
    camera = tag(bpy.data.cameras.new("qnav follow"))
    camera.lens, camera.sensor_width, camera.sensor_fit = FOLLOW_LENS_MM, SENSOR_MM, "HORIZONTAL"
    b = np.asarray(data["boundary"], dtype=float)
    camera.clip_start = 0.01 * drawing_scale(b)
    camera.clip_end = float(np.linalg.norm(b[3:] - b[:3])) * 10
    obj = link(bpy.data.objects.new(names.camera("follow"), camera), part)
    frames = np.array([shot.first for shot in shots], dtype=float)
    rotations = []
    for shot in shots:
        obj.location = shot.location
        _look_at(obj, shot.target)
        rotations.append(tuple(obj.rotation_euler))
    action = animate(obj, "qnav follow camera")
    for i in range(3):
        keyframes(fcurve(action, obj, "location", i), frames,
                  np.array([shot.location[i] for shot in shots]), "CONSTANT")
        keyframes(fcurve(action, obj, "rotation_euler", i), frames,
                  np.array([r[i] for r in rotations]), "CONSTANT")
    return obj
