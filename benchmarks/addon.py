"""The add-on's scene on a big map: how long it takes to build, and how fast the 3D View plays
it, before and after, side by side in one run; with ``--drag``, live editing instead (a block
dragged in a real window, once per re-plan kind); with ``--plan-fly``, Plan & Fly in the bpy
module after Load Map (both: ``benchmarks/live_editing.py``, against 1242278 by default).

    .venv/bin/python benchmarks/addon.py [--maps city] [--before REF | --before-root DIR]
                                         [--seconds 12] [--blender blender]

"Before" is the add-on of git ref ``--before`` (default: the commit before the add-on's scene
was made lighter), checked out in a temporary worktree, or of an existing checkout
(``--before-root``, used as it is); "after" is this checkout, drawing objects as Plan & Fly
does, and "overlay" this checkout drawing as a re-plan does (the tree, path, trajectory and
shells by the viewport overlay's draw handler, the drone an object; its build s is a re-plan's
in-place update, the first build aside). All draw the very same mission.npz (``qnav fly``,
seed 0). Rows per map and version:

- build s: ``build_scene`` plus the first evaluation of the scene, median of 3, in the bpy
  module (this interpreter's) and in the windowed Blender;
- viewport fps: the 3D View (1280x800 window, Workbench solid, material colours) playing the
  animation with sync off, so every frame is evaluated and drawn, for ``--seconds``, in a
  Blender binary with a window on a virtual X screen (``xvfb-run``; software OpenGL here);
- CPU ms/frame: the Blender process's CPU time (all its threads, software OpenGL's included)
  per played frame: on a machine shared with other work it moves far less than the wall
  clock's fps.

An "empty scene" row gives Blender's own cost of playing in that window, which no add-on can
remove: the add-on's share of a frame is its frame time minus that.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SESSION = Path(__file__).with_name("addon_session.py")
LIGHTER_SCENE_PARENT = "c077c4e"
"""The last commit whose add-on drew every shell as its own object and every curve point."""


def fly(map_name: str, out: Path) -> Path:
    """The mission every row draws."""
    qnav = Path(sys.executable).with_name("qnav")
    subprocess.run([str(qnav), "fly", str(ROOT / "maps" / f"{map_name}.txt"), "--seed", "0",
                    "--iterations", "3000", "--out", str(out), "--no-plots"], check=True,
                   capture_output=True)
    return out / "mission.npz"


def session(root: Path, npz: str, seconds: float, blender: str | None,
            mode: str = "objects") -> dict:
    """One build (bpy module when ``blender`` is None, else a windowed Blender) as JSON;
    ``mode`` ``objects`` or ``overlay`` (``addon_session``)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        args = [str(root), npz, str(out), str(seconds), mode]
        if blender is None:
            cmd = [sys.executable, str(SESSION), *args]
        else:
            cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", blender, "--factory-startup",
                   "--python", str(SESSION), "--", *args]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                              env={"HOME": tmp, "PATH": "/usr/bin:/bin"})
        if not out.exists():
            raise SystemExit(f"session failed: {done.stderr[-800:]}")
        return json.loads(out.read_text())


VERSIONS = (("before", "objects"), ("after", "objects"), ("overlay", "overlay"))
"""The rows of a map: label and ``addon_session`` mode ("before" and "after" draw objects)."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", default=None, help="bundled maps (default city; --drag: "
                        "window,forest,city; --plan-fly: window,city)")
    parser.add_argument("--before", default=None, help="git ref of 'before' (default "
                        f"{LIGHTER_SCENE_PARENT}; --drag and --plan-fly: 1242278)")
    parser.add_argument("--before-root", type=Path, default=None,
                        help="an existing checkout as 'before' (no worktree is made)")
    parser.add_argument("--seconds", type=float, default=12.0, help="playback per row")
    parser.add_argument("--blender", default=shutil.which("blender"))
    parser.add_argument("--drag", action="store_true", help="live editing in a window")
    parser.add_argument("--plan-fly", action="store_true", help="Plan & Fly in the bpy module")
    parser.add_argument("--numba-path", default=None,
                        help="--drag: numba for the Blender binary's Python (live_editing.py)")
    parser.add_argument("--screen", default="1024x768",
                        help="--drag: the virtual screen, WIDTHxHEIGHT (Blender's window fills it)")
    args = parser.parse_args()
    import live_editing

    if args.drag or args.plan_fly:
        return live_editing.run(args)
    args.maps, args.before = args.maps or "city", args.before or LIGHTER_SCENE_PARENT
    if not args.blender or not shutil.which("xvfb-run"):
        raise SystemExit("needs a Blender binary (--blender) and xvfb-run for the viewport rows")
    with tempfile.TemporaryDirectory() as tmp, \
            live_editing.before_checkout(args.before, args.before_root) as before:
        rows = measure(args, before, Path(tmp))
    live_editing.print_table(("map", "add-on", "build s (bpy 4.5)", "build s (window)",
                              "viewport fps", "ms/frame", "add-on ms/frame", "CPU ms/frame"),
                             rows)
    return 0


def measure(args, before: Path, tmp: Path) -> list[tuple[str, ...]]:
    """The table's rows: the empty scene, then per map each of ``VERSIONS`` and the ratios of
    the add-on's share of a frame to before's."""
    rows = []
    empty = session(ROOT, "-", args.seconds, args.blender)
    rows.append(("-", "empty scene", "", "", f"{empty['fps']:.2f}",
                 f"{1e3 / empty['fps']:.0f}", "", f"{empty['cpu_ms']:.0f}"))
    for name in args.maps.split(","):
        npz = str(fly(name, tmp / name))
        share, cpu = {}, {}
        for label, mode in VERSIONS:
            root = before if label == "before" else ROOT
            module = session(root, npz, args.seconds, None, mode)
            window = session(root, npz, args.seconds, args.blender, mode)
            if mode == "overlay" and (window.get("overlay_error") or not window.get("overlay_draws")):
                raise SystemExit(f"the overlay did not draw: {window.get('overlay_error')}")
            if mode == "overlay":
                print(f"{name}: the overlay's draw callback took {window['overlay_ms']:.2f} ms"
                      f" a draw over {window['overlay_draws']} draws, its batches"
                      f" {window['overlay_build_ms']:.0f} ms once; vertices"
                      f" {window['overlay_vertices']}", file=sys.stderr)
            frame_ms = 1e3 / window["fps"]
            share[label] = frame_ms - 1e3 / empty["fps"]
            cpu[label] = window["cpu_ms"] - empty["cpu_ms"]
            rows.append((name, label, f"{module['build_s']:.3f}", f"{window['build_s']:.3f}",
                         f"{window['fps']:.2f}", f"{frame_ms:.0f}", f"{share[label]:.0f}",
                         f"{window['cpu_ms']:.0f}"))
        for label in ("after", "overlay"):
            rows.append((name, f"{label}/before", "", "", "", "",
                         f"{share[label] / share['before']:.2f}x",
                         f"{cpu[label] / cpu['before']:.2f}x (add-on's CPU)"))
    return rows


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except KeyboardInterrupt:  # the worktree and the Blender sessions are gone by now
        print("benchmarks/addon.py: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
