"""A render's own scene: built from a mission's arrays, its static boxes merged, engine, lights,
world and cameras set, and the parts each picture shows.

Only API that both the ``bpy`` module 4.5 and Debian's Blender 3.4 binary have is used (version
differences live in ``compat``). A figure is a set of the scene's parts (sub-collections of
``qnav``); the others are hidden from the render, never deleted.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import bpy
import numpy as np
from mathutils import Vector

from qnav_core.base.errors import OptionsError

from .. import draw as builders
from .. import names
from ..compat import eevee_engine, set_output, set_world_color
from .options import (
    AUTO_MIN_PACE_PX,
    AUTO_REFERENCE_WIDTH_PX,
    ENGINES,
    PictureOptions,
    RenderOptions,
)

FIGURES = {
    "1_inflated": ("map", "inflated"),
    "2_tree": ("map", "tree"),
    "3_path": ("map", "path", "trajectory"),
    "4_flown": ("map", "drone"),
}
"""The original work's four figures: the inflated environment, the RRT tree, the path (red)
with its waypoints (green) and the trajectory (coloured by speed), and the flown path."""
VIDEO_PARTS = ("map", "trajectory", "drone")
"""The video shows the map, the trajectory ahead of the drone in its speed colours (the HUD's
legend reads them) and the drone with its trail growing behind it."""

WORLD_RGB = (0.92, 0.93, 0.95)
SUN_DIRECTION = (-0.35, -0.5, -1.0)
"""Cycles and EEVEE light: a sun from the south-west and above, plus the pale world colour as
ambient light. Workbench uses its studio light and ignores both."""
SUN_STRENGTH = 3.0
VIDEO_AA = "5"
"""Workbench anti-aliasing samples for video: 1.6x faster than the stills' 8 on a software GL
and indistinguishable after H.264."""

Progress = Callable[[int, int, str], None]
"""``progress(done, total, what)``: called after each image is written."""


def prepare(data: dict, options: RenderOptions) -> bpy.types.Scene:
    """A fresh scene of the mission's arrays ``data``, ready to render with ``options``: built
    by the add-on's builders, its boxes merged (not with ``--legacy``), a chase camera if the
    video needs one, engine, lights and cameras set. OptionsError if ``--frames`` run past the
    flight."""
    picture = options.picture
    bpy.ops.wm.read_factory_settings(use_empty=True)  # no startup cube, light or camera
    scene = bpy.context.scene
    builders.build_scene(scene, data, fps=picture.fps, speed=picture.speed)
    if not options.legacy:
        merge_boxes(scene)  # the same geometry in a few objects: less to sync a render
    has_flight = "pos" in data
    frames = options.frames
    if has_flight and frames is not None and frames[1] > scene.frame_end:
        raise OptionsError(f"--frames {frames[0]}-{frames[1]}: the flight has frames"
                           f" 1-{scene.frame_end} at {picture.fps} fps and speed {picture.speed:g}")
    configure(scene, picture, data["boundary"])
    if has_flight:
        name = choose_camera(scene, data, picture) if picture.camera == "auto" else picture.camera
        if name == "chase":
            builders.build_chase_camera(scene, data, fps=picture.fps, speed=picture.speed)
        elif name == "follow":
            builders.build_follow_camera(scene, data, picture.resolution, fps=picture.fps,
                                         speed=picture.speed)
            draw_for_follow(data, picture)
        scene[VIDEO_CAMERA] = name
    return scene


TEAM_CAMERAS = ("auto", "oblique", "top")
"""A team's video is filmed from a whole-map camera (``auto``: the oblique one): the chase and
following cameras follow one drone."""


def prepare_team(drones: list[tuple[str, dict]], options: RenderOptions) -> bpy.types.Scene:
    """A fresh scene of a team's missions (``(name, arrays)`` in the team file's order), ready
    to render with ``options`` as ``prepare`` readies one mission's: every drone in its colour
    (``draw.team``). OptionsError for what a team's render cannot do yet: the chase or
    following camera, a video split into chunks or frame images, ``--frames`` past the end."""
    picture = options.picture
    if picture.camera not in TEAM_CAMERAS:
        raise OptionsError(f"--camera {picture.camera}: a team's video is filmed from the whole"
                           f" map ({', '.join(TEAM_CAMERAS)})")
    if options.video_strategy() in ("chunks", "frames") and not options.no_video:
        raise OptionsError("a team's video renders in one process: drop --jobs, --scheduler"
                           " and --frame-images")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    builders.build_team_scene(scene, drones, fps=picture.fps, speed=picture.speed)
    if not options.legacy:
        merge_boxes(scene)
    frames = options.frames
    if frames is not None and frames[1] > scene.frame_end:
        raise OptionsError(f"--frames {frames[0]}-{frames[1]}: the flights have frames"
                           f" 1-{scene.frame_end} at {picture.fps} fps and speed {picture.speed:g}")
    configure(scene, picture, drones[0][1]["boundary"])
    scene[VIDEO_CAMERA] = "oblique" if picture.camera == "auto" else picture.camera
    return scene


VIDEO_CAMERA = "qnav video camera"
"""The scene's custom property naming the video's camera (``auto`` resolved by ``prepare``)."""


def video_camera(scene: bpy.types.Scene, asked: str) -> str:
    """The camera the video is filmed from: ``asked``, or what ``prepare`` chose for ``auto``."""
    return str(scene.get(VIDEO_CAMERA, asked)) if asked == "auto" else asked


def draw_for_follow(data: dict, picture: PictureOptions) -> None:
    """Size the drone, its trail and the trajectory for the following camera's close view
    rather than a whole-map view: the lines keep the share of the picture they have in a
    whole-map view (their radii scaled by the view's width over the map's diagonal), and the
    drone is drawn ``FOLLOW_DRONE_PX`` across (no larger than in the whole-map view)."""
    from qnav_core.scene.drawing import drone_size
    from qnav_core.scene.follow import follow_px_per_m
    from qnav_core.scene.legibility import FOLLOW_DRONE_PX, diagonal

    px_per_m = follow_px_per_m(data["t"], data["vel"], picture.fps, picture.speed)
    width, height = picture.resolution
    lines = min(1.0, width / px_per_m / diagonal(data["boundary"]))
    for name in ("qnav trajectory", names.TRAIL):
        obj = bpy.data.objects.get(name)
        if obj is not None:
            obj.data.bevel_depth *= lines
    unit = height / 540
    drone = bpy.data.objects[names.DRONE]
    scale = min(1.0, FOLLOW_DRONE_PX * unit / px_per_m / drone_size(data["boundary"]))
    drone.scale = (scale, scale, scale)


def choose_camera(scene: bpy.types.Scene, data: dict, picture: PictureOptions) -> str:
    """``oblique`` where the drone's median step in the whole-map oblique camera (at the
    video's fps and speed, in pixels of a frame ``AUTO_REFERENCE_WIDTH_PX`` wide) is at least
    ``AUTO_MIN_PACE_PX`` while it flies, else ``follow``: a fixed whole-map view of a big map
    shows the drone standing still."""
    from bpy_extras.object_utils import world_to_camera_view

    from qnav_core.scene.drawing import flight_frames
    from qnav_core.scene.follow import screen_pace

    _, sample = flight_frames(np.asarray(data["t"]), picture.fps, picture.speed)
    cam = camera("oblique")
    width, height = picture.resolution
    pixels = []
    for p in np.asarray(data["pos"], dtype=float)[sample]:
        ndc = world_to_camera_view(scene, cam, Vector(p))
        pixels.append((ndc.x * width, (1.0 - ndc.y) * height))
    speeds = np.linalg.norm(np.asarray(data["vel"], dtype=float)[sample], axis=1)
    pace = screen_pace(np.array(pixels), speeds) * AUTO_REFERENCE_WIDTH_PX / width
    return "oblique" if pace >= AUTO_MIN_PACE_PX else "follow"


def configure(scene: bpy.types.Scene, picture: PictureOptions, boundary) -> None:
    """Engine, resolution, lights and world for a render of the built scene; cameras re-framed
    for the resolution."""
    if picture.engine not in ENGINES:
        raise ValueError(f"unknown engine {picture.engine!r}; choose from {', '.join(ENGINES)}")
    render = scene.render
    render.engine = {"workbench": "BLENDER_WORKBENCH", "cycles": "CYCLES",
                     "eevee": eevee_engine()}[picture.engine]
    render.resolution_x, render.resolution_y = picture.resolution
    render.resolution_percentage = 100
    render.fps = picture.fps
    render.fps_base = 1.0
    render.film_transparent = False
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "MATERIAL"
    shading.show_object_outline = False  # it would turn thin lines into outline only
    shading.show_cavity = True
    scene.view_settings.view_transform = "Standard"  # the map's own colours, not Filmic/AgX's
    if picture.engine == "cycles":
        scene.cycles.device = "CPU"
        scene.cycles.samples = picture.samples
        scene.cycles.use_denoising = False  # OIDN is not in every build (Debian's 3.4 lacks it)
        render.use_persistent_data = True  # keep the scene's BVH between video frames
    _light(scene)
    builders.fit_cameras(scene, boundary)


def _light(scene: bpy.types.Scene) -> None:
    """The pale world and the sun (made once per scene)."""
    world = scene.world or builders.tag(bpy.data.worlds.new("qnav world"))
    set_world_color(world, WORLD_RGB)
    scene.world = world
    if bpy.data.objects.get("qnav sun") is None:
        light = builders.tag(bpy.data.lights.new("qnav sun", "SUN"))
        light.energy = SUN_STRENGTH
        sun = bpy.data.objects.new("qnav sun", light)
        sun.rotation_euler = (-Vector(SUN_DIRECTION)).to_track_quat("Z", "Y").to_euler()
        builders.collection(scene, "cameras").objects.link(sun)


MERGED_PARTS = ("map", "inflated")
"""The parts whose boxes ``merge_boxes`` joins: static, and thousands of objects on a city."""


def merge_boxes(scene: bpy.types.Scene) -> int:
    """Join each static part's visible mesh objects into one object per material (the same
    faces, moved into world coordinates) and take the originals out of the scene: a render
    builds and syncs its objects one by one, which on the city's 2,400 was most of a small
    window's render time. For a render's own scene (the add-on keeps one object per block, to
    select and edit). Returns the number of objects merged."""
    merged = 0
    for part in MERGED_PARTS:
        sub = bpy.data.collections.get(f"{builders.COLLECTION} {part}")
        if sub is None:
            continue
        groups: dict[str, list[bpy.types.Object]] = {}
        for obj in sub.objects:
            if obj.type == "MESH" and not obj.hide_render and len(obj.data.materials) == 1:
                groups.setdefault(obj.data.materials[0].name, []).append(obj)
        for name, objects in groups.items():
            if len(objects) >= 2:
                _join(sub, f"qnav merged {part} {name}", objects)
                merged += len(objects)
    return merged


def _join(sub: bpy.types.Collection, name: str, objects: list[bpy.types.Object]) -> None:
    """One object ``name`` in ``sub`` with the faces of ``objects`` (which leave ``sub``)."""
    verts, faces = [], []
    for obj in objects:
        mesh, matrix = obj.data, np.array(obj.matrix_world)
        co = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", co)
        co = co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
        base = sum(len(v) for v in verts)
        verts.append(co)
        faces += [[base + i for i in polygon.vertices] for polygon in mesh.polygons]
    joined = builders.tag(bpy.data.meshes.new(name))
    joined.from_pydata(np.concatenate(verts).tolist(), [], faces)
    joined.materials.append(objects[0].data.materials[0])
    sub.objects.link(bpy.data.objects.new(name, joined))
    for obj in objects:
        sub.objects.unlink(obj)


def show_only(scene: bpy.types.Scene, parts) -> None:
    """Render only these parts of the qnav scene, every team drone's too (the others stay,
    hidden from the render)."""
    for part in builders.PARTS:
        for sub in builders.part_collections(part):
            sub.hide_render = part not in parts and part != "cameras"


def _has(part: str) -> bool:
    return any(len(sub.objects) > 0 for sub in builders.part_collections(part))


def available_figures() -> list[str]:
    """The figures whose parts the scene has (no tree, path or flight: no such figure)."""
    return [name for name, parts in FIGURES.items() if all(_has(p) for p in parts)]


def camera(name: str) -> bpy.types.Object:
    """The scene's camera ``name`` (oblique, top, chase); ValueError if it has none."""
    obj = bpy.data.objects.get(f"qnav camera {name}")
    if obj is None:
        raise ValueError(f"the scene has no {name} camera")
    return obj


def frames_as_png(scene: bpy.types.Scene, camera_name: str, compression: int) -> bpy.types.Object:
    """Set the scene up to render video frames one by one as 8-bit RGB PNGs: the video's parts,
    its camera (returned) and anti-aliasing."""
    show_only(scene, VIDEO_PARTS)
    scene.camera = camera(camera_name)
    scene.display.render_aa = VIDEO_AA
    set_output(scene.render.image_settings, "PNG")
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.color_depth = "8"
    scene.render.image_settings.compression = compression
    return scene.camera


class FrameClock:
    """``i of n, elapsed, remaining`` for a progress line (remaining from the mean so far)."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def line(self, done: int, total: int) -> str:
        """The progress after ``done`` of ``total`` images."""
        elapsed = time.perf_counter() - self.t0
        remaining = elapsed / done * (total - done) if done else math.nan
        return f"{done} of {total}, {elapsed:.2f} s elapsed, {remaining:.1f} s remaining"
