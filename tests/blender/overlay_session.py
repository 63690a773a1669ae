"""Run inside a windowed Blender (see test_overlay_window.py): load a map, fly its mission and
draw it twice as a re-plan does (the overlay, the drone's objects updated in place), add a
preview, turn every Show toggle on, then let the 3D View draw frames (timers and the draw
handler work here) and write what the overlay did as JSON (and a screenshot beside it)."""

import json
import sys
import time
from pathlib import Path

argv = sys.argv[sys.argv.index("--") + 1 :]
ROOT, MAP, OUT = Path(argv[0]), argv[1], Path(argv[2])
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import blender_addon  # noqa: E402
from blender_addon import names, overlay, redraw, work  # noqa: E402

blender_addon.register()
scene = bpy.context.scene
settings = scene.qnav
settings.map_path = MAP
state = {"t0": time.time(), "ticks": 0, "version": list(bpy.app.version)}


def finish(outcome: str) -> None:
    parts = {part: [o.name for o in bpy.data.collections[names.part_collection(part)].all_objects]
             if names.part_collection(part) in bpy.data.collections else []
             for part in ("tree", "path", "trajectory", "inflated", "drone")}
    try:
        bpy.ops.screen.screenshot(filepath=str(OUT.with_suffix(".png")))
    except Exception as err:  # noqa: BLE001 - a picture for people, not the verdict
        state["screenshot_error"] = str(err)
    OUT.write_text(json.dumps({**state, "outcome": outcome, "draws": overlay.draws(),
                               "error": overlay.error(), "failures": overlay.failures(),
                               "parts": parts, "held": sorted(overlay.drawn()),
                               "visible": sorted(overlay.drawn(visible=True))}))
    bpy.ops.wm.quit_blender()


def setup() -> None:
    work.load_map(scene, settings)
    drones = []
    for _ in range(2):  # the second drawing flies the first one's drone objects
        built = work.draw(scene, settings, work.prepare(settings).fly(), as_overlay=True)
        root = bpy.data.objects[names.DRONE]
        drones.append((root.as_pointer(), root.animation_data.action.as_pointer(),
                       len(bpy.data.objects), len(bpy.data.actions)))
    state["status"] = built["report"].message
    state["drone_reused"] = drones[0] == drones[1]
    settings.draw_tree = True
    path = np.asarray(built["mission"].arrays()["waypoints"])[:3] + [0.0, 0.5, 0.0]
    overlay.show_preview(path, np.array([False, True]))


def tick():
    try:
        if state["ticks"] == 0:
            setup()
        state["ticks"] += 1
        redraw.views()
        if overlay.draws() >= 5 and state["ticks"] >= 5:
            finish("drawn")
            return None
        if time.time() - state["t0"] > 120:
            finish("timeout")
            return None
        return 0.2
    except Exception as err:  # noqa: BLE001 - reported in the JSON
        import traceback

        state["session_error"] = f"{err}\n{traceback.format_exc()}"
        finish("error")
        return None


bpy.app.timers.register(tick, first_interval=0.5)
