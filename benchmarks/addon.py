"""The add-on's scene on a big map: how long it takes to build, and how fast the 3D View plays
it, before and after, side by side in one run.

    .venv/bin/python benchmarks/addon.py [--maps city] [--before REF] [--seconds 12]
                                         [--blender blender]

"Before" is the add-on of git ref ``--before`` (default: the commit before the add-on's scene
was made lighter), checked out in a temporary worktree; "after" is this checkout. Both draw
the very same mission.npz (``qnav fly``, seed 0). Rows per map and version:

- build s: ``build_scene`` plus the first evaluation of the scene, median of 3, in the bpy
  module (this interpreter's) and in the windowed Blender;
- viewport fps: the 3D View (1280x800 window, Workbench solid, material colours) playing the
  animation with sync off, so every frame is evaluated and drawn, for ``--seconds``, in a
  Blender binary with a window on a virtual X screen (``xvfb-run``; software OpenGL here).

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


def session(root: Path, npz: str, seconds: float, blender: str | None) -> dict:
    """One build (bpy module when ``blender`` is None, else a windowed Blender) as JSON."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        args = [str(root), npz, str(out), str(seconds)]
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", default="city", help="bundled maps (default city)")
    parser.add_argument("--before", default=LIGHTER_SCENE_PARENT, help="git ref of 'before'")
    parser.add_argument("--seconds", type=float, default=12.0, help="playback per row")
    parser.add_argument("--blender", default=shutil.which("blender"))
    args = parser.parse_args()
    if not args.blender or not shutil.which("xvfb-run"):
        raise SystemExit("needs a Blender binary (--blender) and xvfb-run for the viewport rows")
    with tempfile.TemporaryDirectory() as tmp:
        before = Path(tmp) / "before"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(before),
                        args.before], check=True, capture_output=True)
        try:
            rows = []
            empty = session(ROOT, "-", args.seconds, args.blender)
            rows.append(("-", "empty scene", "", "", f"{empty['fps']:.2f}",
                         f"{1e3 / empty['fps']:.0f}", ""))
            for name in args.maps.split(","):
                npz = str(fly(name, Path(tmp) / name))
                share = {}
                for label, root in (("before", before), ("after", ROOT)):
                    module = session(root, npz, args.seconds, None)
                    window = session(root, npz, args.seconds, args.blender)
                    frame_ms = 1e3 / window["fps"]
                    share[label] = frame_ms - 1e3 / empty["fps"]
                    rows.append((name, label, f"{module['build_s']:.3f}",
                                 f"{window['build_s']:.3f}", f"{window['fps']:.2f}",
                                 f"{frame_ms:.0f}", f"{share[label]:.0f}"))
                rows.append((name, "after/before", "", "", "", "",
                             f"{share['after'] / share['before']:.2f}x"))
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(before)],
                           capture_output=True)
    header = ("map", "add-on", "build s (bpy 4.5)", "build s (window)", "viewport fps",
              "ms/frame", "add-on ms/frame")
    print("| " + " | ".join(header) + " |")
    print("|" + " --- |" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except KeyboardInterrupt:  # the worktree and the Blender sessions are gone by now
        print("benchmarks/addon.py: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
