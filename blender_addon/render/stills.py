"""Stills: one PNG of each of the original work's four figures from each still camera."""

from __future__ import annotations

from pathlib import Path

import bpy

from ..compat import set_output
from .scene import FIGURES, Progress, available_figures, camera, show_only

STILL_CAMERAS = ("oblique", "top")
STILL_AA = "8"
"""Workbench anti-aliasing samples for stills: Blender's default (video takes fewer)."""


def still_names() -> set[str]:
    """Every still's file name: what a render's output folder may hold of them."""
    return {f"{figure}_{name}.png" for figure in FIGURES for name in STILL_CAMERAS}


def render_stills(scene: bpy.types.Scene, out: Path, figures=None, cameras=STILL_CAMERAS,
                  progress: Progress | None = None, transparent: bool = False) -> list[Path]:
    """One PNG per figure and camera, ``out/<figure>_<camera>.png``; with ``transparent`` the
    world behind the scene is left out (alpha 0) and the PNGs are RGBA."""
    figures = available_figures() if figures is None else figures
    set_output(scene.render.image_settings, "PNG")
    scene.render.image_settings.color_mode = "RGBA" if transparent else "RGB"
    scene.display.render_aa = STILL_AA
    scene.render.film_transparent = transparent
    try:
        return _render_each(scene, out, figures, cameras, progress)
    finally:
        scene.render.film_transparent = False  # the video after them is opaque (H.264)


def _render_each(scene: bpy.types.Scene, out: Path, figures, cameras,
                 progress: Progress | None) -> list[Path]:
    jobs = [(f, c) for f in figures for c in cameras]
    written = []
    for k, (figure, name) in enumerate(jobs):
        parts = FIGURES[figure]
        show_only(scene, parts)
        scene.frame_set(scene.frame_end if "drone" in parts else scene.frame_start)
        scene.camera = camera(name)
        path = out / f"{figure}_{name}.png"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        written.append(path)
        if progress is not None:
            progress(k + 1, len(jobs), str(path))
    return written
