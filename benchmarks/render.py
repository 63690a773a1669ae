"""Headless render speed: the bpy module (4.5 LTS, and any other bpy: 5.0, 5.3) against a
Blender binary (Debian's 3.4), side by side in one run, on the same mission and scene.

    .venv/bin/python benchmarks/render.py [--maps forest,city] [--frames 120] [--cycles-frames 8]
                                          [--blender blender] [--python .venv313/bin/python ...]

``--python`` adds the bpy module of another interpreter (a venv with qnav and that bpy installed,
e.g. ``.venv313`` from ``.ci/run``); this interpreter's bpy is always the first.

The mission is flown once (``qnav fly``, seed 0, 3,000 planner iterations) and every render
loads its ``mission.npz`` (``--from-npz``), so each row renders the very same scene. Rows:

- Workbench video at 1280x720, ``--frames`` frames from the oblique camera;
- Cycles (CPU, 16 samples, no denoiser) video at 640x360, ``--cycles-frames`` frames;
- the four figures' stills (each from the oblique and the top camera: 8 PNGs) at 1280x720 with
  Workbench.

``--before WORKTREE`` instead compares the default video (``--camera auto``, the overlay on) of
each map at 960x540 with a checkout of the code before issue 27 (``git worktree add W
1242278``): seconds a frame and the share of consecutive frame pairs, while the drone flies, in
which at least 50 pixels changed (with the overlay, and outside its HUD, legend and inset).

Times are the render script's own progress clock (first image started to last written), so
Python start-up, ``import bpy``, flying and building the scene are excluded; ``setup s`` gives
the rest of the process's wall time. Frames per second = images / render seconds.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "render_mission.py"
CLOCK = re.compile(r"(?:still|video frame) (\d+) of (\d+), ([\d.]+) s elapsed")

ROWS = [
    ("workbench video", ["--engine", "workbench", "--resolution", "1280x720", "--no-stills"],
     "frames", "legacy"),
    ("cycles video", ["--engine", "cycles", "--samples", "16", "--resolution", "640x360",
                      "--no-stills"], "cycles_frames", "legacy"),
    ("workbench 8 stills", ["--engine", "workbench", "--resolution", "1280x720", "--no-video"],
     None, "legacy"),
]
"""(name, options, frame-count option, how the row compares): a "legacy" row runs twice, the
way before (``--legacy``: every block its own object, every frame rendered whole by Blender and
its encoder) and today's, and gives today's lowest SSIM against the way before (over 10 frames
spread over the video, or over the 8 stills)."""


def decode(mp4: Path) -> np.ndarray:
    """Every frame of an MP4, (n, h, w, 3) uint8, decoded by ffmpeg."""
    from qnav_core.scene.video import find_ffmpeg

    probe = subprocess.run([find_ffmpeg(), "-i", str(mp4)], capture_output=True, text=True).stderr
    width, height = map(int, re.search(r", (\d{2,5})x(\d{2,5})", probe).groups())
    raw = subprocess.run([find_ffmpeg(), "-v", "error", "-i", str(mp4), "-f", "rawvideo",
                          "-pix_fmt", "rgb24", "-"], capture_output=True, check=True).stdout
    return np.frombuffer(raw, np.uint8).reshape(-1, height, width, 3)


def stills_ssim(a: Path, b: Path) -> float:
    """The lowest SSIM over the stills of two folders, by name."""
    from skimage.io import imread
    from skimage.metrics import structural_similarity

    names = sorted(p.name for p in a.glob("*.png"))
    assert names and names == sorted(p.name for p in b.glob("*.png"))
    return min(structural_similarity(imread(a / n)[..., :3], imread(b / n)[..., :3],
                                     channel_axis=2) for n in names)


def video_ssim(a: Path, b: Path, samples: int = 10) -> float:
    """The lowest SSIM over ``samples`` frames spread over two videos of the same frames."""
    from skimage.metrics import structural_similarity

    x, y = decode(a), decode(b)
    picks = np.linspace(0, min(len(x), len(y)) - 1, samples).astype(int)
    return min(structural_similarity(x[k], y[k], channel_axis=2) for k in picks)


CHANGED_LEVEL = 10
"""A pixel changed between two frames when its grey level moved by more than this (of 255):
above H.264's noise on a still picture, below any drawn edge's contrast."""
CHANGED_PIXELS = 50
"""A frame pair shows the drone moving when at least this many pixels changed (issue 27)."""


def gray(mp4: Path) -> np.ndarray:
    """Every frame of an MP4 as grey levels, (n, h, w) uint8."""
    from qnav_core.scene.video import find_ffmpeg

    rgb = decode(mp4)
    raw = subprocess.run([find_ffmpeg(), "-v", "error", "-i", str(mp4), "-f", "rawvideo",
                          "-pix_fmt", "gray", "-"], capture_output=True, check=True).stdout
    return np.frombuffer(raw, np.uint8).reshape(rgb.shape[:3])


def flying_frames(npz: Path, fps: int = 30) -> tuple[int, int]:
    """The video frames (from 1) from the drone's first to its last at over a tenth of its top
    speed."""
    from qnav_core.scene.drawing import flight_frames

    data = np.load(npz)
    frames, sample = flight_frames(data["t"], fps)
    speed = np.linalg.norm(data["vel"][sample], axis=1)
    moving = np.flatnonzero(speed > 0.1 * speed.max())
    return int(frames[moving[0]]), int(frames[moving[-1]])


def overlay_mask(npz: Path, size: tuple[int, int], frames: tuple[int, int]) -> np.ndarray:
    """(h, w) True where the HUD, the legend and the inset are drawn (not the drone's marker):
    the pixels the overlay changes on blank frames, over frames spread across the video."""
    import json

    from qnav_core.scene.hud import Overlay

    data = dict(np.load(npz))
    report_path = npz.parent / "report.json"
    report = json.loads(report_path.read_text()) if report_path.exists() else None
    overlay = Overlay(data, report, npz.parent.name, size, 30, 1.0, frames)
    mask = np.zeros((size[1], size[0]), bool)
    for k in np.linspace(frames[0], frames[1], 12).astype(int):
        for level in (0, 255):
            blank = np.full((size[1], size[0], 3), level, np.uint8)
            mask |= (overlay.apply(blank, int(k), None) != blank).any(axis=2)
    return mask


def moving_pairs(mp4: Path, npz: Path, frames: tuple[int, int],
                 mask: np.ndarray | None = None) -> float:
    """The fraction of consecutive frame pairs, while the drone flies, in which at least
    ``CHANGED_PIXELS`` pixels changed by more than ``CHANGED_LEVEL`` (outside ``mask``)."""
    video = gray(mp4).astype(np.int16)
    fly_first, fly_last = flying_frames(npz)
    lo, hi = max(frames[0], fly_first), min(frames[1], fly_last)
    counts = []
    for k in range(lo, hi):
        changed = np.abs(video[k + 1 - frames[0]] - video[k - frames[0]]) > CHANGED_LEVEL
        if mask is not None:
            changed &= ~mask
        counts.append(int(changed.sum()))
    return float(np.mean(np.array(counts) >= CHANGED_PIXELS)) if counts else float("nan")


def fly_mission(map_name: str, tmp: Path) -> Path:
    """The bundled map's mission, flown once (``qnav fly``, seed 0, 3,000 planner iterations)
    into ``tmp/MAP``, for every row to render from its ``mission.npz``."""
    mission = tmp / map_name
    subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly",
                    str(ROOT / "maps" / f"{map_name}.txt"), "--iterations", "3000",
                    "--no-plots", "--out", str(mission)], check=True, cwd=ROOT,
                   capture_output=True)
    return mission


def default_video(args: argparse.Namespace) -> int:
    """Today's default video (camera auto, overlay on) against the code before issue 27 (a
    worktree of 1242278, ``--before``) at 960x540, Workbench, in one run: seconds a frame and
    the share of frame pairs that show the drone moving (with the overlay, and outside its
    panels)."""
    size = (960, 540)
    before = Path(args.before)
    print(f"{'map':<8} {'code':<8} {'camera':<9} {'frames':>7} {'s/frame':>8} {'ratio':>6}"
          f" {'moving pairs':>13} {'outside HUD':>12}")
    print("-" * 78)
    with tempfile.TemporaryDirectory() as tmp:
        for map_name in args.maps.split(","):
            mission = fly_mission(map_name, Path(tmp))
            npz = mission / "mission.npz"
            last = min(args.video_frames, flying_frames(npz)[1] + 30)
            frames = (1, last)
            common = ["--from-npz", str(npz), "--no-stills", "--resolution", f"{size[0]}x{size[1]}",
                      "--frames", f"{frames[0]}-{frames[1]}"]
            mask = overlay_mask(npz, size, frames)
            old_time = None
            for code, script, path in (("1242278", before / "scripts" / "render_mission.py", before),
                                       ("today", SCRIPT, ROOT)):
                out = Path(tmp) / f"{map_name}_{code}"
                env = {**os.environ, "PYTHONPATH": str(path)}
                done = subprocess.run([sys.executable, str(script), *common, "--out", str(out)],
                                      capture_output=True, text=True, env=env)
                if done.returncode != 0:
                    raise SystemExit(f"{code}: exit {done.returncode}\n{done.stderr[-2000:]}")
                clock = CLOCK.findall(done.stderr)[-1]
                images, seconds = int(clock[0]), float(clock[2])
                mp4 = sorted(out.glob("*.mp4"))[0]
                per = seconds / images
                ratio = f"{per / old_time:.2f}" if old_time else ""
                old_time = old_time or per
                camera = mp4.stem.split("_", 1)[1]
                print(f"{map_name:<8} {code:<8} {camera:<9} {images:>7} {per:>8.3f} {ratio:>6}"
                      f" {moving_pairs(mp4, npz, frames):>13.1%}"
                      f" {moving_pairs(mp4, npz, frames, mask):>12.1%}", flush=True)
    return 0


def command(runner: str, blender: bool) -> list[str]:
    """How a runner starts render_mission.py: a Python with bpy, or a Blender binary."""
    if blender:
        return [runner, "-b", "--python-exit-code", "1", "--python", str(SCRIPT), "--"]
    return [runner, str(SCRIPT)]


def version(runner: str, blender: bool) -> str:
    """The runner's Blender version, as its rows are labelled."""
    if blender:
        out = subprocess.run([runner, "--version"], capture_output=True, text=True).stdout
        return "binary " + out.split()[1]
    out = subprocess.run([runner, "-c", "import bpy; print(bpy.app.version_string)"],
                         capture_output=True, text=True).stdout
    return "bpy module " + out.strip().split()[0]


def run(prefix: list[str], args: list[str]) -> tuple[int, float, float]:
    """(images, render seconds, total wall seconds) of one render_mission.py process."""
    t0 = time.perf_counter()
    done = subprocess.run([*prefix, *args], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{prefix[0]}: exit {done.returncode}\n{done.stderr[-2000:]}")
    last = CLOCK.findall(done.stderr)[-1]
    return int(last[0]), float(last[2]), wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", default="forest,city", help="bundled maps (default forest,city)")
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--cycles-frames", type=int, default=8)
    parser.add_argument("--blender", default=shutil.which("blender"))
    parser.add_argument("--python", action="append", default=[],
                        help="another interpreter with bpy and qnav (repeatable)")
    parser.add_argument("--before", metavar="WORKTREE",
                        help="compare the default video with this checkout of the code before"
                        " issue 27 (1242278) instead: forest and city at 960x540")
    parser.add_argument("--video-frames", type=int, default=100_000,
                        help="with --before: at most this many frames from the first")
    args = parser.parse_args()
    if args.before:
        return default_video(args)
    runners = [(py, False) for py in [sys.executable, *args.python]]
    runners += [(args.blender, True)] if args.blender else []
    versions = [version(runner, blender) for runner, blender in runners]
    print(", ".join(versions) + "\n")
    print(f"{'map':<8} {'render':<20} {'Blender':<18} {'way':<7} {'images':>6} {'render s':>9}"
          f" {'s/image':>8} {'setup s':>8} {'speed-up':>8} {'SSIM':>7}")
    print("-" * 104)
    with tempfile.TemporaryDirectory() as tmp:
        for map_name in args.maps.split(","):
            mission = fly_mission(map_name, Path(tmp))
            for k, (name, extra, frames_key, compare) in enumerate(ROWS):
                if frames_key is not None:
                    extra = extra + ["--frames", f"1-{getattr(args, frames_key)}"]
                ways = [("before", ["--legacy"]), ("today", [])] if compare else [("today", [])]
                for j, (runner, blender) in enumerate(runners):
                    before = None
                    for way, switch in ways:
                        out = Path(tmp) / f"{map_name}_{k}_{j}_{way}"
                        images, seconds, wall = run(command(runner, blender), [
                            "--from-npz", str(mission / "mission.npz"), *extra, *switch,
                            "--out", str(out)])
                        videos = sorted(out.glob("*.mp4"))
                        gain = ssim = ""
                        if before is not None:
                            gain = f"{before[0] / (seconds / images):.1f}x"
                            ssim = (f"{video_ssim(before[1], videos[0]):.4f}" if videos
                                    else f"{stills_ssim(before[1], out):.4f}")
                        before = (seconds / images, videos[0] if videos else out)
                        print(f"{map_name:<8} {name:<20} {versions[j]:<18} {way:<7} {images:>6}"
                              f" {seconds:>9.2f} {seconds / images:>8.3f} {wall - seconds:>8.2f}"
                              f" {gain:>8} {ssim:>7}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
