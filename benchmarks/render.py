"""Headless render speed: the bpy module (4.5 LTS) against a Blender binary (Debian's 3.4), side
by side in one run, on the same mission and scene.

    .venv/bin/python benchmarks/render.py [--map maps/forest.txt] [--frames 60] [--cycles-frames 8]
                                          [--blender blender]

The mission is flown once (``qnav fly``, seed 0, 3,000 planner iterations) and every render
loads its ``mission.npz`` (``--from-npz``), so each row renders the very same scene. Rows:

- Workbench video at 1280x720, ``--frames`` frames from the oblique camera;
- Cycles (CPU, 16 samples, no denoiser) video at 640x360, ``--cycles-frames`` frames;
- the four figures' stills (each from the oblique and the top camera: 8 PNGs) at 1280x720 with
  Workbench.

Times are the render script's own progress clock (first image started to last written), so
Python start-up, ``import bpy``, flying and building the scene are excluded; ``setup s`` gives
the rest of the process's wall time. Frames per second = images / render seconds.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "render_mission.py"
CLOCK = re.compile(r"(?:still|video frame) (\d+) of (\d+), ([\d.]+) s elapsed")

ROWS = [
    ("workbench video", ["--engine", "workbench", "--resolution", "1280x720", "--no-stills"], "frames"),
    ("cycles video", ["--engine", "cycles", "--samples", "16", "--resolution", "640x360",
                      "--no-stills"], "cycles_frames"),
    ("workbench 8 stills", ["--engine", "workbench", "--resolution", "1280x720", "--no-video"], None),
]


def run(mode: str, blender: str | None, args: list[str]) -> tuple[int, float, float]:
    """(images, render seconds, total wall seconds) of one render_mission.py process."""
    if mode == "module":
        cmd = [sys.executable, str(SCRIPT), *args]
    else:
        cmd = [blender, "-b", "--python-exit-code", "1", "--python", str(SCRIPT), "--", *args]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{mode}: exit {done.returncode}\n{done.stderr[-2000:]}")
    last = CLOCK.findall(done.stderr)[-1]
    return int(last[0]), float(last[2]), wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=str(ROOT / "maps" / "forest.txt"))
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--cycles-frames", type=int, default=8)
    parser.add_argument("--blender", default=shutil.which("blender"))
    args = parser.parse_args()
    modes = ["module"] + (["blender"] if args.blender else [])
    with tempfile.TemporaryDirectory() as tmp:
        mission = Path(tmp) / "mission"
        subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly", args.map, "--iterations",
                        "3000", "--no-plots", "--out", str(mission)], check=True, cwd=ROOT)
        versions = {"module": "bpy module " + subprocess.run(
            [sys.executable, "-c", "import bpy; print(bpy.app.version_string)"],
            capture_output=True, text=True).stdout.strip().split()[0]}
        if args.blender:
            out = subprocess.run([args.blender, "--version"], capture_output=True, text=True).stdout
            versions["blender"] = "binary " + out.split()[1]
        print(f"{Path(args.map).name}, {', '.join(versions.values())}\n")
        print(f"{'render':<20} {'mode':<18} {'images':>6} {'render s':>9} {'images/s':>9}"
              f" {'s/image':>8} {'setup s':>8}")
        print("-" * 84)
        for k, (name, extra, frames_key) in enumerate(ROWS):
            if frames_key is not None:
                extra = extra + ["--frames", f"1-{getattr(args, frames_key)}"]
            for mode in modes:
                out = Path(tmp) / f"{k}_{mode}"
                images, seconds, wall = run(mode, args.blender, [
                    "--from-npz", str(mission / "mission.npz"), *extra, "--out", str(out)])
                print(f"{name:<20} {versions[mode]:<18} {images:>6} {seconds:>9.2f}"
                      f" {images / seconds:>9.2f} {seconds / images:>8.3f} {wall - seconds:>8.2f}",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
