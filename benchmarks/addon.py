"""The add-on's scene on a big map: how long it takes to build, and how fast the 3D View plays
it, before and after, side by side in one run; with ``--drag``, live editing instead: a block
dragged in a real window, once per re-plan kind; with ``--plan-fly``, Plan & Fly in the bpy
module after Load Map.

    .venv/bin/python benchmarks/addon.py [--maps city] [--before REF] [--seconds 12]
                                         [--blender blender]
    .venv/bin/python benchmarks/addon.py --drag [--maps window,forest,city] [--before 1242278]
    .venv/bin/python benchmarks/addon.py --plan-fly [--maps window,city] [--before 1242278]

``--drag`` (tests/blender/drag_session.py, one windowed Blender per map, code and kind, events
simulated: G, an axis, mouse moves, the distance typed, Enter): the time from the key press to
the first preview drawn (and qnav's part of it: from the first change of the map Blender
reported to the preview in the overlay), previews while dragging, the viewport's frame time while dragging
(median and worst), the time from the drag's end (Enter) to the drawn mission, and, of that,
the part after Blender handed the end to qnav (the rest is the window's own event and frame
latency). Kinds: ``kept`` (a block far from the path moved further away), ``repaired`` (a
block dropped onto the path's longest segment), ``full`` (the start marker moved). An "empty
scene" row gives Blender's own frame time dragging the factory cube.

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


LIVE_EDITING_PARENT = "1242278"
"""The main of the live-editing issue: re-plan on change after 0.6 s of quiet, a whole mission."""
DRAG = Path(__file__).resolve().parents[1] / "tests" / "blender" / "drag_session.py"
KINDS = ("kept", "repaired", "full")


def drag_session(root: Path, map_name: str, kind: str, blender: str) -> dict:
    """One windowed Blender dragging once (``kind``) on ``map_name`` with the add-on of ``root``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "drag.json"
        map_file = "-" if map_name == "-" else str(root / "maps" / f"{map_name}.txt")
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", blender, "--factory-startup",
               "--enable-event-simulate", "--python", str(DRAG), "--", str(root), map_file,
               str(out), kind, "no-esc"]
        subprocess.run(cmd, capture_output=True, text=True, timeout=900,
                       env={"HOME": tmp, "PATH": "/usr/bin:/bin"})
        if not out.exists():
            return {"outcome": "no result"}
        return json.loads(out.read_text())


def drag_rows(maps: list[str], before: Path, blender: str) -> list[tuple]:
    empty = drag_session(ROOT, "-", "empty", blender).get("drags") or [{}]
    frame = empty[0].get("frame_ms") or [float("nan")] * 2
    rows = [("-", "empty scene (factory cube)", "", "", "", f"{frame[0]:.0f} / {frame[1]:.0f}",
             "", "", "")]
    for name in maps:
        for kind in KINDS:
            for label, root in (("before", before), ("after", ROOT)):
                done = drag_session(root, name, kind, blender)
                drag = (done.get("drags") or [{}])[0]
                if done.get("outcome") != "ended" or not drag:
                    rows.append((name, kind, label, str(done.get("outcome"))[:60], "", "", "",
                                 "", ""))
                    continue
                frame = drag.get("frame_ms") or [float("nan")] * 2
                first, first_qnav = drag.get("first_preview_s"), drag.get("first_preview_qnav_s")
                qnav = drag["drawn_s"] - drag["drag_ended_s"]
                rows.append((name, kind, label,
                             f"{first:.2f} ({first_qnav:.2f})" if first is not None else "-",
                             str(drag["previews"]), f"{frame[0]:.0f} / {frame[1]:.0f}",
                             f"{drag['drawn_s']:.2f}",
                             f"{qnav:.2f}" if qnav == qnav else "-",
                             drag.get("replan", "")[:70]))
    return rows


def plan_fly_rows(maps: list[str], before: Path) -> list[tuple]:
    """Plan & Fly in the bpy module after Load Map (median of 3 after one warm-up), each code."""
    rows = []
    for name in maps:
        seconds = {}
        for label, root in (("before", before), ("after", ROOT)):
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "pf.json"
                subprocess.run([sys.executable, str(Path(__file__).with_name("plan_fly_session.py")),
                                str(root), str(root / "maps" / f"{name}.txt"), str(out)],
                               capture_output=True, timeout=900)
                seconds[label] = json.loads(out.read_text())["seconds"] if out.exists() else None
            rows.append((name, label, " / ".join(f"{t:.2f}" for t in seconds[label] or [])))
        if seconds["before"] and seconds["after"]:
            ratio = sorted(seconds["before"])[1] / sorted(seconds["after"])[1]
            rows.append((name, "before/after", f"{ratio:.1f}x"))
    return rows


def print_table(header: tuple, rows: list[tuple]) -> None:
    print("| " + " | ".join(header) + " |")
    print("|" + " --- |" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")


def with_before(ref: str, work) -> None:
    """Run ``work(before_root)`` with ``ref`` checked out in a temporary worktree."""
    with tempfile.TemporaryDirectory() as tmp:
        before = Path(tmp) / "before"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(before), ref],
                       check=True, capture_output=True)
        try:
            work(before)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(before)],
                           capture_output=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", default=None, help="bundled maps (default city; --drag: "
                        "window,forest,city; --plan-fly: window,city)")
    parser.add_argument("--before", default=None, help="git ref of 'before' (default "
                        f"{LIGHTER_SCENE_PARENT}; --drag and --plan-fly: {LIVE_EDITING_PARENT})")
    parser.add_argument("--seconds", type=float, default=12.0, help="playback per row")
    parser.add_argument("--blender", default=shutil.which("blender"))
    parser.add_argument("--drag", action="store_true", help="live editing in a window")
    parser.add_argument("--plan-fly", action="store_true", help="Plan & Fly in the bpy module")
    args = parser.parse_args()
    if args.plan_fly:
        maps = (args.maps or "window,city").split(",")
        with_before(args.before or LIVE_EDITING_PARENT, lambda before: print_table(
            ("map", "add-on", "Plan & Fly s (3 runs after a warm-up)"),
            plan_fly_rows(maps, before)))
        return 0
    if not args.blender or not shutil.which("xvfb-run"):
        raise SystemExit("needs a Blender binary (--blender) and xvfb-run for the window rows")
    if args.drag:
        maps = (args.maps or "window,forest,city").split(",")
        with_before(args.before or LIVE_EDITING_PARENT, lambda before: print_table(
            ("map", "kind", "add-on", "first preview s (qnav's)", "previews", "frame ms (median / worst)",
             "drag end to drawn s", "of which qnav s", "re-plan"),
            drag_rows(maps, before, args.blender)))
        return 0
    args.maps = args.maps or "city"
    args.before = args.before or LIGHTER_SCENE_PARENT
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
