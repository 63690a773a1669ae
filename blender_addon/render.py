"""Renders of a built qnav scene: stills of the original work's four figures from each camera,
and a video of the flight.

Only API that both the ``bpy`` module 4.5 and Debian's Blender 3.4 binary have is used (version
differences live in ``compat``). A figure is a set of the scene's parts (sub-collections of
``qnav``); the others are hidden from the render, never deleted.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

from . import draw as builders
from .compat import eevee_engine, set_output, set_world_color

ENGINES = ("workbench", "cycles", "eevee")
"""Workbench (the default) is fast and needs no GPU; Cycles on the CPU for quality; EEVEE runs
on a software GL here and is slow (tens of seconds a frame)."""

FIGURES = {
    "1_inflated": ("map", "inflated"),
    "2_tree": ("map", "tree"),
    "3_path": ("map", "path", "trajectory"),
    "4_flown": ("map", "drone"),
}
"""The original work's four figures: the inflated environment, the RRT tree, the path (red)
with its waypoints (green) and the trajectory (coloured by speed), and the flown path."""
VIDEO_PARTS = ("map", "drone")
"""The video shows the map, the drone and its trail growing behind it."""
CAMERAS = ("oblique", "top", "chase")
STILL_CAMERAS = ("oblique", "top")

WORLD_RGB = (0.92, 0.93, 0.95)
SUN_DIRECTION = (-0.35, -0.5, -1.0)
"""Cycles and EEVEE light: a sun from the south-west and above, plus the pale world colour as
ambient light. Workbench uses its studio light and ignores both."""
SUN_STRENGTH = 3.0
STILL_AA = "8"
VIDEO_AA = "5"
"""Workbench anti-aliasing samples: 8 (Blender's default) for stills; 5 for video, 1.6x faster
on a software GL and indistinguishable after H.264."""


@dataclass(frozen=True)
class RenderSettings:
    engine: str = "workbench"
    samples: int = 16
    """Cycles samples per pixel."""
    resolution: tuple[int, int] = (1280, 720)
    fps: int = builders.FPS


def configure(scene: bpy.types.Scene, settings: RenderSettings, boundary) -> None:
    """Engine, resolution, lights and world for a render of the built scene; cameras re-framed
    for the resolution."""
    if settings.engine not in ENGINES:
        raise ValueError(f"unknown engine {settings.engine!r}; choose from {', '.join(ENGINES)}")
    render = scene.render
    render.engine = {"workbench": "BLENDER_WORKBENCH", "cycles": "CYCLES",
                     "eevee": eevee_engine()}[settings.engine]
    render.resolution_x, render.resolution_y = settings.resolution
    render.resolution_percentage = 100
    render.fps = settings.fps
    render.fps_base = 1.0
    render.film_transparent = False
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "MATERIAL"
    shading.show_object_outline = False  # it would turn thin lines into outline only
    shading.show_cavity = True
    scene.view_settings.view_transform = "Standard"  # the map's own colours, not Filmic/AgX's
    if settings.engine == "cycles":
        scene.cycles.device = "CPU"
        scene.cycles.samples = settings.samples
        scene.cycles.use_denoising = False  # OIDN is not in every build (Debian's 3.4 lacks it)
        render.use_persistent_data = True  # keep the scene's BVH between video frames
    world = scene.world or builders.tag(bpy.data.worlds.new("qnav world"))
    set_world_color(world, WORLD_RGB)
    scene.world = world
    if bpy.data.objects.get("qnav sun") is None:
        light = builders.tag(bpy.data.lights.new("qnav sun", "SUN"))
        light.energy = SUN_STRENGTH
        sun = bpy.data.objects.new("qnav sun", light)
        sun.rotation_euler = (-Vector(SUN_DIRECTION)).to_track_quat("Z", "Y").to_euler()
        builders.collection(scene, "cameras").objects.link(sun)
    builders.fit_cameras(scene, boundary)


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
            if len(objects) < 2:
                continue
            verts, faces = [], []
            for obj in objects:
                mesh, matrix = obj.data, np.array(obj.matrix_world)
                co = np.empty(len(mesh.vertices) * 3)
                mesh.vertices.foreach_get("co", co)
                co = co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
                base = sum(len(v) for v in verts)
                verts.append(co)
                faces += [[base + i for i in polygon.vertices] for polygon in mesh.polygons]
            joined = builders.tag(bpy.data.meshes.new(f"qnav merged {part} {name}"))
            joined.from_pydata(np.concatenate(verts).tolist(), [], faces)
            joined.materials.append(objects[0].data.materials[0])
            sub.objects.link(bpy.data.objects.new(f"qnav merged {part} {name}", joined))
            for obj in objects:
                sub.objects.unlink(obj)
            merged += len(objects)
    return merged


def show_only(scene: bpy.types.Scene, parts) -> None:
    """Render only these parts of the qnav scene (the others stay, hidden from the render)."""
    for part in builders.PARTS:
        sub = bpy.data.collections.get(f"{builders.COLLECTION} {part}")
        if sub is not None:
            sub.hide_render = part not in parts and part != "cameras"


def _has(part: str) -> bool:
    sub = bpy.data.collections.get(f"{builders.COLLECTION} {part}")
    return sub is not None and len(sub.objects) > 0


def available_figures() -> list[str]:
    """The figures whose parts the scene has (no tree, path or flight: no such figure)."""
    return [name for name, parts in FIGURES.items() if all(_has(p) for p in parts)]


def _camera(name: str) -> bpy.types.Object:
    obj = bpy.data.objects.get(f"qnav camera {name}")
    if obj is None:
        raise ValueError(f"the scene has no {name} camera")
    return obj


Progress = Callable[[int, int, str], None]
"""``progress(done, total, what)``: called after each image is written."""


def render_stills(scene: bpy.types.Scene, out: Path, figures=None, cameras=STILL_CAMERAS,
                  progress: Progress | None = None) -> list[Path]:
    """One PNG per figure and camera, ``out/<figure>_<camera>.png``."""
    figures = available_figures() if figures is None else figures
    set_output(scene.render.image_settings, "PNG")
    scene.render.image_settings.color_mode = "RGB"
    scene.display.render_aa = STILL_AA
    jobs = [(f, c) for f in figures for c in cameras]
    written = []
    for k, (figure, camera) in enumerate(jobs):
        parts = FIGURES[figure]
        show_only(scene, parts)
        scene.frame_set(scene.frame_end if "drone" in parts else scene.frame_start)
        scene.camera = _camera(camera)
        path = out / f"{figure}_{camera}.png"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        written.append(path)
        if progress is not None:
            progress(k + 1, len(jobs), str(path))
    return written


FRAME_NAME = "frame_{:06d}.png"
"""A video frame rendered as an image (a chunk of a video split across workers)."""


def _video_frames_as_png(scene: bpy.types.Scene, camera: str, compression: int) -> bpy.types.Object:
    """Set the scene up to render video frames one by one as 8-bit RGB PNGs: the video's parts,
    its camera (returned) and anti-aliasing."""
    show_only(scene, VIDEO_PARTS)
    scene.camera = _camera(camera)
    scene.display.render_aa = VIDEO_AA
    set_output(scene.render.image_settings, "PNG")
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.color_depth = "8"
    scene.render.image_settings.compression = compression
    return scene.camera


def render_frames(scene: bpy.types.Scene, folder: Path, camera: str, frames: tuple[int, int],
                  progress: Progress | None = None) -> list[Path]:
    """The video's frames ``frames`` (inclusive) as 8-bit RGB PNGs (lossless, so that chunks
    rendered apart and encoded once give the video one process would), with the video's parts,
    camera and anti-aliasing: ``folder/frame_000001.png`` and on."""
    first, last = frames
    _video_frames_as_png(scene, camera, compression=15)  # Blender's default: fast, lossless
    written = []
    for frame in range(first, last + 1):
        scene.frame_set(frame)
        path = folder / FRAME_NAME.format(frame)
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        written.append(path)
        if progress is not None:
            progress(frame - first + 1, last - first + 1, f"frame {frame}")
    return written


def render_video(scene: bpy.types.Scene, path: Path, camera: str = "oblique",
                 frames: tuple[int, int] | None = None,
                 progress: Progress | None = None) -> Path:
    """An H.264 MP4 of frames ``frames`` (inclusive; default all) from ``camera``, at the
    scene's fps, written to ``path``."""
    first, last = frames or (scene.frame_start, scene.frame_end)
    scene.frame_start, scene.frame_end = first, last
    show_only(scene, VIDEO_PARTS)
    scene.camera = _camera(camera)
    scene.display.render_aa = VIDEO_AA
    set_output(scene.render.image_settings, "FFMPEG")
    ffmpeg = scene.render.ffmpeg
    ffmpeg.format = "MPEG4"
    ffmpeg.codec = "H264"
    ffmpeg.constant_rate_factor = "HIGH"
    ffmpeg.ffmpeg_preset = "GOOD"
    ffmpeg.gopsize = scene.render.fps
    scene.render.use_file_extension = True
    scene.render.filepath = str(path.with_suffix("")) + "_"
    total = last - first + 1
    done = [0]

    def on_frame(*_args) -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], total, f"frame {scene.frame_current}")

    bpy.app.handlers.render_write.append(on_frame)
    try:
        bpy.ops.render.render(animation=True)
    finally:
        bpy.app.handlers.render_write.remove(on_frame)
    # Blender names a movie after its frame range; give it the name asked for.
    written = Path(scene.render.frame_path(frame=first))
    written.replace(path)
    return path


class FrameClock:
    """``i of n, elapsed, remaining`` for a progress line (remaining from the mean so far)."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def line(self, done: int, total: int) -> str:
        elapsed = time.perf_counter() - self.t0
        remaining = elapsed / done * (total - done) if done else math.nan
        return f"{done} of {total}, {elapsed:.2f} s elapsed, {remaining:.1f} s remaining"


# ------------------------------------------------------------------ the video, incrementally

WINDOW_PAD_PX = 16
"""Pixels rendered around what changes between two frames: the anti-aliasing filter and
Workbench's cavity read neighbours, so only the inner part of a window is kept."""
WINDOW_KEEP_PX = 6
"""Pixels kept around what changes (inside ``WINDOW_PAD_PX``)."""
FULL_FRAME_FRACTION = 0.5
"""A window larger than this fraction of the frame is rendered as a whole frame."""
DRONE_REACH = 0.6
"""The drone's reach from its centre, in drone sizes (rotor tips are at 0.57)."""


@dataclass(frozen=True)
class Window:
    """A pixel rectangle of the frame, ``x0 <= x < x1``, ``y0 <= y < y1``, y from the top."""

    x0: int
    y0: int
    x1: int
    y1: int

    @property
    def area(self) -> int:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    def grown(self, pad: int, width: int, height: int) -> Window:
        return Window(max(self.x0 - pad, 0), max(self.y0 - pad, 0), min(self.x1 + pad, width),
                      min(self.y1 + pad, height))


def changed_window(scene: bpy.types.Scene, camera: bpy.types.Object, centres, reach: float,
                   width: int, height: int, shadow_floor: float | None = None) -> Window | None:
    """The pixels a fixed camera sees change between two frames: the box of cubes of half-size
    ``reach`` about the drone's centres at both (the trail's new piece lies between them) and,
    with ``shadow_floor`` (the floor's height, m), the cubes' shadows: their sweep along the
    sun's direction down to the floor, on which every shadow of them falls. None if any corner
    is behind the camera."""
    from bpy_extras.object_utils import world_to_camera_view

    sun = Vector(SUN_DIRECTION).normalized()
    corners = []
    for centre in centres:
        for dx in (-reach, reach):
            for dy in (-reach, reach):
                for dz in (-reach, reach):
                    corner = Vector(centre) + Vector((dx, dy, dz))
                    corners.append(corner)
                    if shadow_floor is not None and corner.z > shadow_floor:
                        corners.append(corner + sun * ((shadow_floor - corner.z) / sun.z))
    xs, ys = [], []
    for corner in corners:
        ndc = world_to_camera_view(scene, camera, corner)
        if ndc.z <= 0:
            return None
        xs.append(ndc.x * width)
        ys.append((1.0 - ndc.y) * height)
    x0, x1 = max(int(math.floor(min(xs))), 0), min(int(math.ceil(max(xs))), width)
    y0, y1 = max(int(math.floor(min(ys))), 0), min(int(math.ceil(max(ys))), height)
    if x1 <= x0 or y1 <= y0:
        return Window(0, 0, 0, 0)  # off screen: nothing changes
    return Window(x0, y0, x1, y1)


class SubWindowCamera:
    """The scene's camera narrowed to a pixel window of its frame: the render resolution is the
    window's, and the sensor (or orthographic scale) and shift are set so that every pixel of
    the window is exactly that pixel of the whole frame (same size, same place, same
    anti-aliasing jitter); in Cycles, a render border. ``restore`` puts everything back."""

    def __init__(self, scene: bpy.types.Scene, camera: bpy.types.Object):
        self.scene, self.data = scene, camera.data
        render = scene.render
        self.size = (render.resolution_x, render.resolution_y)
        data = self.data
        self.saved = (data.sensor_fit, data.sensor_width, data.ortho_scale, data.shift_x,
                      data.shift_y)
        width, height = self.size
        fit = data.sensor_fit if data.sensor_fit != "AUTO" else (
            "HORIZONTAL" if width >= height else "VERTICAL")
        along = width if fit == "HORIZONTAL" else height
        sensor = data.sensor_width if fit == "HORIZONTAL" or data.sensor_fit == "AUTO" else data.sensor_height
        self.pixel_sensor = sensor / along  # mm of sensor per pixel
        self.pixel_ortho = data.ortho_scale / along  # m of view per pixel
        # The frame's shift in pixels: Blender measures it in the fitted dimension (the longer
        # one with AUTO).
        self.centre_px = (data.shift_x * along, data.shift_y * along)

    def narrow(self, window: Window) -> None:
        width, height = self.size
        if self.scene.render.engine == "CYCLES":
            # Cycles renders a border alone, in the whole frame's pixel coordinates: the same
            # pixels, sampling noise included (Workbench draws the whole frame for a border).
            render = self.scene.render
            render.use_border, render.use_crop_to_border = True, True
            render.border_min_x, render.border_max_x = window.x0 / width, window.x1 / width
            render.border_min_y = 1.0 - window.y1 / height  # the border's y is up
            render.border_max_y = 1.0 - window.y0 / height
            return
        w, h = window.x1 - window.x0, window.y1 - window.y0
        data, render = self.data, self.scene.render
        render.resolution_x, render.resolution_y = w, h
        data.sensor_fit = "HORIZONTAL"
        data.sensor_width = self.pixel_sensor * w
        data.ortho_scale = self.pixel_ortho * w
        cx = (window.x0 + window.x1) / 2 - width / 2
        cy = height / 2 - (window.y0 + window.y1) / 2  # shift's y is up
        # Blender's shift is in units of the fitted dimension (here the width)
        data.shift_x = (self.centre_px[0] + cx) / w
        data.shift_y = (self.centre_px[1] + cy) / w

    def restore(self) -> None:
        data, render = self.data, self.scene.render
        render.use_border = False
        render.resolution_x, render.resolution_y = self.size
        (data.sensor_fit, data.sensor_width, data.ortho_scale, data.shift_x,
         data.shift_y) = self.saved


def _render_pixels(scene: bpy.types.Scene, scratch: Path) -> np.ndarray:
    """Render the scene's current frame and return its pixels, (h, w, 3) uint8, top row first."""
    scene.render.filepath = str(scratch)
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(scratch), check_existing=False)
    try:
        w, h = image.size
        pixels = np.empty(w * h * image.channels, dtype=np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    rgb = pixels.reshape(h, w, -1)[::-1, :, :3]
    return np.rint(rgb * 255.0).astype(np.uint8)


def render_video_incremental(scene: bpy.types.Scene, path: Path, camera: str, frames,
                             reach: float, shadow_floor: float | None = None,
                             progress: Progress | None = None) -> Path:
    """The video of a fixed camera, each frame rendered only where it differs from the frame
    before (a window about the drone at both frames; see ``changed_window``) and pasted into
    it, the first frame whole; then encoded once with ffmpeg in Blender's video settings
    (``qnav_core.scene.video.encode_stream``). The same picture as ``render_video`` at a fraction of
    the pixels: Workbench's time per frame goes with the pixels it renders. ``reach`` (m): how
    far from the drone's centre anything of the drone or its trail's new piece is drawn;
    ``shadow_floor``: the floor's height, for engines that cast the sun's shadows (Cycles)."""
    import tempfile

    from qnav_core.scene.video import encode_stream

    first, last = frames or (scene.frame_start, scene.frame_end)
    cam = _video_frames_as_png(scene, camera, compression=0)  # read back at once: no squeezing
    scene.render.use_border = False
    width, height = scene.render.resolution_x, scene.render.resolution_y
    sub = SubWindowCamera(scene, cam)
    total = last - first + 1
    with tempfile.TemporaryDirectory(prefix="qnav-frame-") as temp, \
            encode_stream(path, width, height, scene.render.fps) as stream:
        scratch = Path(temp) / "window.png"
        drone = bpy.data.objects["qnav drone"]
        frame, before = None, None
        try:
            for k in range(first, last + 1):
                scene.frame_set(k)
                now = tuple(drone.matrix_world.translation)
                window = None if frame is None else changed_window(
                    scene, cam, (before, now), reach, width, height, shadow_floor)
                before = now
                if window is None or window.area > FULL_FRAME_FRACTION * width * height:
                    frame = _render_pixels(scene, scratch)
                elif window.area > 0:
                    outer = window.grown(WINDOW_PAD_PX, width, height)
                    keep = window.grown(WINDOW_KEEP_PX, width, height)
                    sub.narrow(outer)
                    try:
                        pixels = _render_pixels(scene, scratch)
                    finally:
                        sub.restore()  # the next window is found in the whole frame's view
                    frame[keep.y0:keep.y1, keep.x0:keep.x1] = pixels[
                        keep.y0 - outer.y0:keep.y1 - outer.y0, keep.x0 - outer.x0:keep.x1 - outer.x0]
                stream.write(frame)
                if progress is not None:
                    progress(k - first + 1, total, f"frame {k}")
        finally:
            sub.restore()
    return path
