"""The video rendered only where it changes shows what rendering every frame whole shows: a
window of the frame rendered alone has the whole frame's pixels there, and the videos agree
(SSIM against the whole-frame renders, the reference being Blender rendering every frame)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tools import decode_video, subprocess_env

bpy = pytest.importorskip("bpy")
structural_similarity = pytest.importorskip("skimage.metrics").structural_similarity

from blender_addon import draw as builders  # noqa: E402
from blender_addon.compat import set_output  # noqa: E402
from blender_addon.render import scene as render_scene  # noqa: E402
from blender_addon.render import windows  # noqa: E402
from blender_addon.render.options import PictureOptions  # noqa: E402
from qnav_core.base.resources import maps_dir  # noqa: E402
from qnav_core.base.settings import replace_setting  # noqa: E402
from qnav_core.mission.run import MissionOptions, run_mission  # noqa: E402
from qnav_core.scene.video import encode_frames  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "render_mission.py"
SIZE = (320, 192)


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("inc") / "m"
    done = subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly",
                           str(maps_dir() / "window.txt"), "--iterations", "300", "--no-plots",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return out / "mission.npz"


@pytest.fixture
def scene():
    options = replace_setting(MissionOptions(), iterations=300, time_budget=None)
    data = run_mission(maps_dir() / "window.txt", options).arrays()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    builders.build_scene(scene, data, fps=30, speed=4.0)
    render_scene.configure(scene, PictureOptions(resolution=SIZE), data["boundary"])
    render_scene.show_only(scene, render_scene.VIDEO_PARTS)
    scene.display.render_aa = render_scene.VIDEO_AA
    set_output(scene.render.image_settings, "PNG")
    scene.render.image_settings.color_mode = "RGB"
    yield scene
    bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.mark.parametrize("camera", ["oblique", "top"])  # perspective and orthographic
@pytest.mark.parametrize("window", [(40, 30, 120, 110), (150, 20, 190, 170), (0, 0, 64, 48),
                                    (250, 150, 320, 192)])
def test_a_window_rendered_alone_has_the_whole_frames_pixels(scene, tmp_path, camera, window):
    cam = bpy.data.objects[f"qnav camera {camera}"]
    scene.camera = cam
    scene.frame_set(scene.frame_end // 2)
    whole = windows.render_pixels(scene, tmp_path / "whole.png")
    sub = windows.SubWindowCamera(scene, cam)
    win = windows.Window(*window)
    sub.narrow(win)
    try:
        alone = windows.render_pixels(scene, tmp_path / "alone.png")
    finally:
        sub.restore()
    assert alone.shape == (win.y1 - win.y0, win.x1 - win.x0, 3)
    assert (scene.render.resolution_x, scene.render.resolution_y) == SIZE  # restored
    assert np.array_equal(windows.render_pixels(scene, tmp_path / "again.png"), whole)
    # Away from the window's cut edges (where the filters lack their neighbours: the video keeps
    # only that part), the same pixels up to Workbench's screen-space noise: a view shifted or
    # scaled by even one pixel would differ along every edge of the scene.
    cut = windows.WINDOW_PAD_PX - windows.WINDOW_KEEP_PX
    top, left = (cut if win.y0 > 0 else 0), (cut if win.x0 > 0 else 0)
    bottom = (win.y1 - win.y0) - (cut if win.y1 < SIZE[1] else 0)
    right = (win.x1 - win.x0) - (cut if win.x1 < SIZE[0] else 0)
    diff = np.abs(alone.astype(int) - whole[win.y0:win.y1, win.x0:win.x1].astype(int))
    core = diff[top:bottom, left:right]
    assert core.size and core.mean() < 2.0 and (core.max(axis=2) > 40).mean() < 0.01, (
        core.mean(), core.max())


def decode(mp4: Path) -> np.ndarray:
    return decode_video(mp4, SIZE)


def render(*args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=600, env=subprocess_env())
    assert done.returncode == 0, done.stderr[-2000:]
    return done


def ssim(a: np.ndarray, b: np.ndarray) -> list[float]:
    assert a.shape == b.shape
    return [structural_similarity(x, y, channel_axis=2) for x, y in zip(a, b)]


@pytest.mark.parametrize(("engine", "camera"), [("workbench", "oblique"), ("workbench", "top"),
                                               ("cycles", "oblique")])
def test_the_video_rendered_where_it_changes_is_the_whole_frames_video(flown, tmp_path, engine,
                                                                       camera):
    """Cycles too: its windows take in the drone's shadow (swept along the sun to the floor)."""
    clip = ["--from-npz", str(flown), "--no-stills", "--frames", "35-58", "--speed", "4",
            "--camera", camera, "--resolution", f"{SIZE[0]}x{SIZE[1]}", "--engine", engine,
            "--samples", "4"]
    render(*clip, "--plain", "--out", str(tmp_path / "new"))  # no overlay: Blender's pixels
    render(*clip, "--frame-images", "--out", str(tmp_path / "frames"))
    render(*clip, "--legacy", "--out", str(tmp_path / "legacy"))
    whole = encode_frames(tmp_path / "frames", 35, 24, 30, tmp_path / "whole.mp4")
    new = decode(tmp_path / "new" / f"flight_{camera}.mp4")
    assert len(new) == 24
    # The same encoder on every frame rendered whole: only the windows' noise differs (and in
    # Cycles the sampling noise, which a window draws afresh).
    assert min(ssim(new, decode(whole))) > (0.99 if engine == "workbench" else 0.98)
    # Blender's own renders and encoder, every frame whole (the way before): the bar.
    assert min(ssim(new, decode(tmp_path / "legacy" / f"flight_{camera}.mp4"))) >= 0.98
