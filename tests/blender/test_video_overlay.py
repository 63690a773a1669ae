"""The default video you can follow (issue 27 items 1 and 2), in the bpy module and a Blender
binary: a title card before the flight, a heads-up display whose numbers change from frame to
frame, and the drone seen moving in nearly every pair of frames while it flies (counted on the
decoded video here, outside the overlay's panels). Small: the window map at 320x180, 4x speed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tools import decode_video, needs_tool, subprocess_env

pytest.importorskip("bpy")

from qnav_core.base.resources import maps_dir  # noqa: E402
from qnav_core.scene.drawing import flight_frames  # noqa: E402
from qnav_core.scene.hud import TITLE_SECONDS, Overlay  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "render_mission.py"
SIZE = (320, 180)
FPS, SPEED = 30, 4.0
CHANGED_LEVEL = 10
"""A pixel changed when its grey level moved by more than this (above H.264's noise)."""
MOVING_PIXELS = 50 * (SIZE[0] * SIZE[1]) / (960 * 540)
"""Issue 27's 50 changed pixels at 960x540, in the same share of this smaller frame (5.6)."""


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("overlay") / "window"
    done = subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly",
                           str(maps_dir() / "window.txt"), "--iterations", "300", "--no-plots",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return out / "mission.npz"


def render(mode: str, *args: str) -> subprocess.CompletedProcess:
    script = [str(SCRIPT), *args]
    cmd = ([sys.executable, *script] if mode == "module" else
           [needs_tool("blender"), "-b", "--python-exit-code", "1", "--python", script[0], "--",
            *script[1:]])
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=subprocess_env())


@pytest.mark.parametrize("mode", ["module", "blender"])
def test_the_default_video_has_a_title_a_hud_and_the_drone_moving(mode, flown, tmp_path):
    out = tmp_path / "out"
    done = render(mode, "--from-npz", str(flown), "--no-stills", "--resolution",
                  f"{SIZE[0]}x{SIZE[1]}", "--speed", str(SPEED), "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    data = dict(np.load(flown))
    frames, sample = flight_frames(data["t"], FPS, SPEED)
    title = int(round(TITLE_SECONDS * FPS))
    video = decode_video(out / "flight_oblique.mp4", SIZE).astype(int)  # the window map: oblique
    assert len(video) == title + len(frames)
    # The title card: one still picture, darker than the flight's first frame.
    assert np.abs(video[1:title] - video[0]).mean() < 1.0
    assert video[:title].mean() < 0.6 * video[title].mean()
    flight = video[title:]
    # The HUD's numbers (its top-left panel) change while the drone flies.
    hud = (slice(0, SIZE[1] // 4), slice(0, SIZE[0] // 3))
    mid = len(flight) // 2
    assert (np.abs(flight[mid][hud] - flight[mid - 3][hud]).max(axis=2) > 60).sum() >= 5
    # The drone is seen moving: outside the overlay's panels (where they draw on blank frames),
    # many pixels change between nearly every two frames while it flies.
    report = json.loads((flown.parent / "report.json").read_text())
    overlay = Overlay(data, report, "window", SIZE, FPS, SPEED, (1, len(frames)))
    panels = np.zeros(SIZE[::-1], bool)
    for k in (1, mid, len(frames)):
        for level in (0, 255):
            blank = np.full((*SIZE[::-1], 3), level, np.uint8)
            panels |= (overlay.apply(blank, k, None) != blank).any(axis=2)
    speed = np.linalg.norm(data["vel"][sample], axis=1)
    flying = np.flatnonzero(speed > 0.1 * speed.max())
    gray = flight.mean(axis=3)
    changed = [((np.abs(gray[k + 1] - gray[k]) > CHANGED_LEVEL) & ~panels).sum()
               for k in range(flying[0], flying[-1])]
    assert np.mean(np.array(changed) >= MOVING_PIXELS) >= 0.9, sorted(changed)[:10]
    # The status at the end, in the report's colour (green for a success), near the bottom.
    assert report["status"] == "success"
    bottom = flight[-1][SIZE[1] // 2:]  # the banner below the middle
    green = (bottom[..., 1] > 150) & (bottom[..., 0] < 120) & (bottom[..., 2] < 140)
    assert green.sum() >= 10


def test_the_overlay_can_be_left_out(flown, tmp_path):
    out = tmp_path / "out"
    done = render("module", "--from-npz", str(flown), "--no-stills", "--resolution",
                  f"{SIZE[0]}x{SIZE[1]}", "--speed", str(SPEED), "--frames", "10-13",
                  "--no-hud", "--no-inset", "--no-title", "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    video = decode_video(out / "flight_oblique.mp4", SIZE).astype(int)
    assert len(video) == 4  # a part of the flight: no title card either
    corner = video[:, : SIZE[1] // 4, : SIZE[0] // 3]
    assert np.abs(corner[-1] - corner[0]).max() < 25  # no numbers changing in the corner
