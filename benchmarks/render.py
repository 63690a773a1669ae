"""Headless render speed: the bpy module (4.5 LTS, and any other bpy: 5.0, 5.3) against a
Blender binary (Debian's 3.4), side by side in one run, on the same mission and scene.

    .venv/bin/python benchmarks/render.py [--map maps/forest.txt] [--frames 60] [--cycles-frames 8]
                                          [--blender blender] [--python .venv313/bin/python ...]

``--python`` adds the bpy module of another interpreter (a venv with qnav and that bpy installed,
e.g. ``.venv313`` from ``.ci/run``); this interpreter's bpy is always the first.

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
    parser.add_argument("--map", default=str(ROOT / "maps" / "forest.txt"))
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--cycles-frames", type=int, default=8)
    parser.add_argument("--blender", default=shutil.which("blender"))
    parser.add_argument("--python", action="append", default=[],
                        help="another interpreter with bpy and qnav (repeatable)")
    args = parser.parse_args()
    runners = [(py, False) for py in [sys.executable, *args.python]]
    runners += [(args.blender, True)] if args.blender else []
    with tempfile.TemporaryDirectory() as tmp:
        mission = Path(tmp) / "mission"
        subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly", args.map, "--iterations",
                        "3000", "--no-plots", "--out", str(mission)], check=True, cwd=ROOT)
        versions = [version(runner, blender) for runner, blender in runners]
        print(f"{Path(args.map).name}, {', '.join(versions)}\n")
        print(f"{'render':<20} {'Blender':<18} {'images':>6} {'render s':>9} {'images/s':>9}"
              f" {'s/image':>8} {'setup s':>8}")
        print("-" * 84)
        for k, (name, extra, frames_key) in enumerate(ROWS):
            if frames_key is not None:
                extra = extra + ["--frames", f"1-{getattr(args, frames_key)}"]
            for j, (runner, blender) in enumerate(runners):
                out = Path(tmp) / f"{k}_{j}"
                images, seconds, wall = run(command(runner, blender), [
                    "--from-npz", str(mission / "mission.npz"), *extra, "--out", str(out)])
                print(f"{name:<20} {versions[j]:<18} {images:>6} {seconds:>9.2f}"
                      f" {images / seconds:>9.2f} {seconds / images:>8.3f} {wall - seconds:>8.2f}",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
