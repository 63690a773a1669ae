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


def render_frames(scene: bpy.types.Scene, folder: Path, camera: str, frames: tuple[int, int],
                  progress: Progress | None = None) -> list[Path]:
    """The video's frames ``frames`` (inclusive) as 8-bit RGB PNGs (lossless, so that chunks
    rendered apart and encoded once give the video one process would), with the video's parts,
    camera and anti-aliasing: ``folder/frame_000001.png`` and on."""
    first, last = frames
    show_only(scene, VIDEO_PARTS)
    scene.camera = _camera(camera)
    scene.display.render_aa = VIDEO_AA
    set_output(scene.render.image_settings, "PNG")
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.color_depth = "8"
    scene.render.image_settings.compression = 15  # Blender's default: fast, still lossless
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
