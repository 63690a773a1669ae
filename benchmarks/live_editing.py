"""Live editing side by side with the code before it (1242278), run by ``benchmarks/addon.py
--drag`` and ``--plan-fly`` (see its docstring): a block dragged in a real window once per
re-plan kind, and Plan & Fly in the bpy module after Load Map.

``--drag`` (tests/blender/drag_session.py, one windowed Blender per map, code and kind, events
simulated: G, an axis, mouse moves, the distance typed, Enter): the time from the key press to
the first preview drawn (and qnav's part of it: from the first change of the map Blender
reported to the preview in the overlay), previews while dragging, the viewport's frame time
while dragging (median and worst), the time from the drag's end (Enter) to the drawn mission,
and, of that, the part after Blender handed the end to qnav (the rest is the window's own event
and frame latency). Kinds: ``kept`` (a block far from the path moved further away),
``repaired`` (a block dropped onto the path's longest segment), ``full`` (the start marker
moved). An "empty scene" row gives Blender's own frame time dragging the factory cube.
``--numba-path DIR`` puts numba (unpacked wheels for the Blender binary's Python) on the windowed
Blender's path, as the extension's bundled wheels would; its kernel must be in numba's cache
for that Python (a flight of ``qnav_core.flight.jit.load_kernel`` with it, once).
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from installed import child_env

ROOT = Path(__file__).resolve().parents[1]

LIVE_EDITING_PARENT = "1242278"
"""The main of the live-editing issue: re-plan on change after 0.6 s of quiet, a whole mission."""
DRAG = ROOT / "tests" / "blender" / "drag_session.py"
KINDS = ("kept", "repaired", "full", "repaired,kept")
"""Each a windowed session's drags; its last drag is the row: "repaired,kept" is a kept edit
after a re-plan (the drawing as it is while editing goes on), where "kept" is the first edit
after Plan & Fly (whose objects the overlay then replaces)."""
KIND_NAMES = {"repaired,kept": "kept, after a re-plan"}


SCREEN = ["1024x768"]
"""``--screen``: the virtual screen Blender's window fills. On software GL a frame's cost grows
with its pixels (the empty scene's: about 180-230 ms at 1024x768, 73 ms at 640x480), and every
drag-end and preview time holds at least one frame."""
NUMBA_PATH: list[str] = []
"""``--numba-path DIR``: a folder with numba and llvmlite for the Blender binary's own Python
(Debian's Blender has none; the extension bundles them), put on its path."""


def drag_session(root: Path, map_name: str, kind: str, blender: str) -> dict:
    """One windowed Blender dragging once (``kind``) on ``map_name`` with the add-on of ``root``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "drag.json"
        map_file = "-" if map_name == "-" else str(root / "maps" / f"{map_name}.txt")
        env = {"HOME": tmp, "PATH": "/usr/bin:/bin"}
        system_env = []
        if NUMBA_PATH:
            env["PYTHONPATH"], system_env = NUMBA_PATH[0], ["--python-use-system-env"]
        cmd = ["xvfb-run", "-a", "-s", f"-screen 0 {SCREEN[0]}x24", blender, "--factory-startup",
               "--enable-event-simulate", *system_env, "--python", str(DRAG), "--", str(root),
               map_file, str(out), kind, "no-esc"]
        subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env)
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
                drag = (done.get("drags") or [{}])[-1]
                kind_name = KIND_NAMES.get(kind, kind)
                if done.get("outcome") != "ended" or not drag:
                    rows.append((name, kind_name, label, str(done.get("outcome"))[:60], "", "",
                                 "", "", ""))
                    continue
                frame = drag.get("frame_ms") or [float("nan")] * 2
                first, first_qnav = drag.get("first_preview_s"), drag.get("first_preview_qnav_s")
                qnav = drag["drawn_s"] - drag["drag_ended_s"]
                rows.append((name, kind_name, label,
                             f"{first:.2f} ({first_qnav:.2f})" if first is not None else "-",
                             f"{drag['previews']}" + (f" ({drag['previews_per_s']:.1f}/s)"
                                                      if drag.get("previews_per_s") else ""),
                             f"{frame[0]:.0f} / {frame[1]:.0f}",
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
                               capture_output=True, timeout=900, env=child_env())
                done = json.loads(out.read_text()) if out.exists() else {}
                seconds[label] = done.get("seconds")
            first = f" (first {done['first']:.2f})" if "first" in done else ""
            rows.append((name, label, " / ".join(f"{t:.2f}" for t in seconds[label] or []) + first))
        if seconds["before"] and seconds["after"]:
            ratio = sorted(seconds["before"])[1] / sorted(seconds["after"])[1]
            rows.append((name, "before/after", f"{ratio:.1f}x"))
    return rows


def print_table(header: tuple, rows: list[tuple]) -> None:
    """A markdown table of ``rows`` under ``header``."""
    print("| " + " | ".join(header) + " |")
    print("|" + " --- |" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")


@contextlib.contextmanager
def before_checkout(ref: str, existing: Path | None = None) -> Iterator[Path]:
    """The 'before' code: ``existing`` as it is, or ``ref`` checked out in a temporary
    worktree for the ``with`` block (removed after, whatever happens)."""
    if existing is not None:
        yield existing
        return
    with tempfile.TemporaryDirectory() as tmp:
        before = Path(tmp) / "before"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(before), ref],
                       check=True, capture_output=True)
        try:
            yield before
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(before)],
                           capture_output=True)


def run(args) -> int:
    """``addon.py --drag`` / ``--plan-fly``: the table, before and after in one run."""
    with before_checkout(args.before or LIVE_EDITING_PARENT, args.before_root) as before:
        if args.plan_fly:
            maps = (args.maps or "window,city").split(",")
            print_table(("map", "add-on", "Plan & Fly s (3 runs after a warm-up)"),
                        plan_fly_rows(maps, before))
            return 0
        maps = (args.maps or "window,forest,city").split(",")
        NUMBA_PATH[:] = [args.numba_path] if args.numba_path else []
        SCREEN[:] = [args.screen]
        print(f"a {args.screen} window on a virtual screen")
        print_table(("map", "kind", "add-on", "first preview s (qnav's)", "previews",
                     "frame ms (median / worst)", "drag end to drawn s", "of which qnav s",
                     "re-plan"), drag_rows(maps, before, args.blender))
    return 0
