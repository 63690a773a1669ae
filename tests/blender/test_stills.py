"""Stills for papers (issue 27 item 3): a figure at print resolution (3840x2160) is the same
picture as at 960x540, only sharper, and ``--transparent`` leaves the background out (alpha 0)
while the map stays opaque. Rendered by the renderer's own code, Workbench, headless."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_addon.render import scene as render_scene  # noqa: E402
from blender_addon.render import stills  # noqa: E402
from blender_addon.render.options import render_options  # noqa: E402
from qnav_core.base.resources import maps_dir  # noqa: E402
from qnav_core.mission.run import MissionOptions, run_mission  # noqa: E402

PRINT = (3840, 2160)
SCREEN = (960, 540)
FIGURE = "3_path"
"""The map, the path and the trajectory: thin lines, what a resolution change could lose."""


@pytest.fixture(scope="module")
def window_data():
    options = MissionOptions.of(seed=0, time_budget=None, iterations=400)
    return run_mission(str(maps_dir() / "window.txt"), options).arrays()


def read_png(path) -> np.ndarray:
    """(h, w, 4) floats 0-1, top row first, as Blender reads the file back."""
    image = bpy.data.images.load(str(path))
    try:
        w, h = image.size
        pixels = np.empty(w * h * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        channels = image.channels
    finally:
        bpy.data.images.remove(image)
    return pixels.reshape(h, w, 4)[::-1], channels


def render(data, size, tmp_path, transparent) -> tuple[np.ndarray, int]:
    scene = render_scene.prepare(data, render_options(resolution=size))
    out = tmp_path / f"{size[0]}"
    out.mkdir()
    [path] = stills.render_stills(scene, out, [FIGURE], cameras=("oblique",),
                                  transparent=transparent)
    assert path.name == f"{FIGURE}_oblique.png" and not scene.render.film_transparent
    return read_png(path)


def test_a_print_resolution_transparent_still_is_the_screen_picture_sharper(window_data, tmp_path,
                                                                            monkeypatch):
    # One anti-aliasing sample instead of the stills' 8: the same resolution path at an eighth
    # of the cost (8 samples of 8.3 million pixels took 108 s on this 2-core machine's software GL).
    monkeypatch.setattr(stills, "STILL_AA", "FXAA")
    big, big_channels = render(window_data, PRINT, tmp_path, transparent=True)
    small, small_channels = render(window_data, SCREEN, tmp_path, transparent=False)
    assert big.shape == (PRINT[1], PRINT[0], 4) and small.shape == (SCREEN[1], SCREEN[0], 4)
    assert big_channels == 4 and small_channels in (3, 4)
    alpha = big[..., 3]
    # The corners are background (the camera frames the map with a margin): see-through.
    for corner in (alpha[:40, :40], alpha[:40, -40:], alpha[-40:, :40], alpha[-40:, -40:]):
        assert corner.max() == 0.0
    assert 0.05 < np.mean(alpha == 1.0) < 0.95  # the map's ground and blocks are opaque
    assert np.all(small[..., 3] == 1.0)  # the screen still is opaque
    # Where the print still is opaque in a whole 4x4 block, its mean is the screen still's
    # pixel (the drawn sizes are fractions of the map, not pixels): the same picture.
    k = PRINT[0] // SCREEN[0]
    blocks = big.reshape(SCREEN[1], k, SCREEN[0], k, 4)
    solid = blocks[..., 3].min(axis=(1, 3)) == 1.0
    mean = blocks[..., :3].mean(axis=(1, 3))
    difference = np.abs(mean - small[..., :3]).max(axis=-1)[solid]
    assert solid.sum() > 0.05 * solid.size
    assert np.median(difference) < 0.03, np.median(difference)
    assert np.mean(difference < 0.1) > 0.95, np.mean(difference < 0.1)
