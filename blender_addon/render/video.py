"""The flight's video, made the way the options choose (``RenderOptions.video_strategy``): as
frame images (one chunk of a split render), split across workers and joined (``chunks``),
rendered only where it changes (``windows``), or every frame whole with Blender's own encoder.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import bpy

from qnav_core.base.errors import QnavError
from qnav_core.scene.drawing import drone_size
from qnav_core.scene.hud import Overlay, OverlayOptions
from qnav_core.scene.legibility import marker_reach
from qnav_core.scene.video import find_ffmpeg

from ..compat import set_output
from ..draw.team import drone_roots
from .options import RenderOptions
from .scene import VIDEO_AA, VIDEO_PARTS, Progress, camera, frames_as_png, show_only, video_camera
from .windows import DRONE_REACH, render_video_incremental

FRAME_NAME = "frame_{:06d}.png"
"""A video frame rendered as an image (a chunk of a video split across workers)."""


def video_name(camera_name: str) -> str:
    """The video's file name for a camera."""
    return f"flight_{camera_name}.mp4"


def render_flight_video(scene: bpy.types.Scene, out: Path, data: dict, options: RenderOptions,
                        npz: Path, progress: Progress | None = None,
                        log: Callable[[str], None] = lambda text: None,
                        report: dict | None = None, map_name: str = "",
                        team: TeamVideo | None = None) -> list[Path]:
    """The video's file (or its frames) in ``out``, the fastest way that gives its picture
    (``options.video_strategy``); ``npz`` is the mission's file, which chunk workers are sent.
    Without ffmpeg, a video rendered where it changes is rendered whole instead. A video qnav
    encodes itself carries the overlay (``qnav_core.scene.hud``: the drone's marker, the HUD,
    the inset, the title card, as the options say), its numbers from ``data`` and ``report``
    (the mission's report.json, if known), its title naming ``map_name``. A ``team``'s video
    (``scene.prepare_team``'s scene; ``data`` the drone its HUD follows) rings every drone
    in its colour; its HUD names the drone it follows, and it has no speed legend (its
    trajectories are in the drones' colours) nor inset (one drone's trail)."""
    name, frames = video_camera(scene, options.picture.camera), options.frames
    strategy = options.video_strategy()
    if strategy == "frames":
        return render_frames(scene, out, name, frames, progress=progress)
    if strategy == "chunks":
        from .chunks import render_video_in_chunks

        return [render_video_in_chunks(npz.read_bytes(), options, frames or (1, scene.frame_end),
                                       out / video_name(name),
                                       blender=bpy.app.binary_path or None, log=log)]
    path = out / video_name(name)
    if (strategy == "windows" or not options.legacy) and _have_ffmpeg(log):
        boundary = data["boundary"]
        # The window takes in the drone as drawn (the overlay draws the ring).
        span = drone_size(boundary) * drone_roots()[0].scale[0]
        picture = options.picture
        first, last = frames or (scene.frame_start, scene.frame_end)
        overlay = None if options.plain else Overlay(
            data, report, map_name, picture.resolution, picture.fps, picture.speed,
            (first, last), OverlayOptions(hud=not options.no_hud,
                                          inset=not options.no_inset and team is None,
                                          legend=not options.no_hud and team is None,
                                          title=not options.no_title),
            subject=team.subject if team is not None else "")
        if overlay is None:  # the 3D ring marks the drone: the window takes it in
            span = max(span, marker_reach(boundary, span) / DRONE_REACH)
        return [render_video_incremental(
            scene, path, name, frames, reach=DRONE_REACH * span,
            shadow_floor=float(boundary[2]) if picture.engine == "cycles" else None,
            progress=progress, overlay=overlay,
            title=overlay is not None and frames is None and not options.no_title,
            always_whole=strategy == "whole", drone_span=span,
            ring_colours=team.ring_colours if team is not None else None)]
    return [render_video(scene, path, name, frames, progress=progress)]


@dataclass(frozen=True)
class TeamVideo:
    """What a team's video burns in beyond one drone's: the drone its HUD follows and each
    drone's ring colour (sRGB 0-255, in the team's order)."""

    subject: str
    ring_colours: list[tuple[int, int, int]]


def _have_ffmpeg(log: Callable[[str], None]) -> bool:
    """Whether ffmpeg is here to encode frames (else say that frames are rendered whole)."""
    try:
        find_ffmpeg()
    except QnavError:
        log("no ffmpeg: every video frame rendered whole (slower)")
        return False
    return True


def render_frames(scene: bpy.types.Scene, folder: Path, camera_name: str,
                  frames: tuple[int, int], progress: Progress | None = None) -> list[Path]:
    """The video's frames ``frames`` (inclusive) as 8-bit RGB PNGs (lossless, so that chunks
    rendered apart and encoded once give the video one process would), with the video's parts,
    camera and anti-aliasing: ``folder/frame_000001.png`` and on."""
    first, last = frames
    frames_as_png(scene, camera_name, compression=15)  # Blender's default: fast, lossless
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


def render_video(scene: bpy.types.Scene, path: Path, camera_name: str = "oblique",
                 frames: tuple[int, int] | None = None,
                 progress: Progress | None = None) -> Path:
    """An H.264 MP4 of frames ``frames`` (inclusive; default all) from ``camera_name``, at the
    scene's fps, written to ``path``, every frame rendered whole and encoded by Blender."""
    first, last = frames or (scene.frame_start, scene.frame_end)
    scene.frame_start, scene.frame_end = first, last
    show_only(scene, VIDEO_PARTS)
    scene.camera = camera(camera_name)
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
