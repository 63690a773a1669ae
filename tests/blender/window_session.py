"""Run inside a windowed Blender (see test_addon_window.py): register the add-on, invoke Plan &
Fly from the 3D View as a click would, let Blender's own event loop drive the modal operator,
optionally press Esc once the mission is under way, and write what happened as JSON."""

import json
import sys
import time
from pathlib import Path

argv = sys.argv[sys.argv.index("--") + 1 :]
ROOT, MAP, OUT, CANCEL = Path(argv[0]), argv[1], Path(argv[2]), argv[3] == "cancel"
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402

import blender_addon  # noqa: E402

blender_addon.register()
scene = bpy.context.scene
scene.qnav.map_path = MAP
if CANCEL:  # plan for long enough that Esc lands while the mission runs, however busy the machine
    scene.qnav.time_budget = 30.0
state = {"invoke": None, "statuses": [], "pressed_esc": False, "t0": time.time()}


def finish(outcome: str) -> None:
    OUT.write_text(json.dumps({**state, "outcome": outcome, "final_status": scene.qnav.status,
                               "drone": "qnav drone" in bpy.data.objects,
                               "seconds": time.time() - state["t0"]}))
    bpy.ops.wm.quit_blender()


def tick():
    window = bpy.context.window_manager.windows[0]
    if state["invoke"] is None:
        area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
        with bpy.context.temp_override(window=window, area=area):
            state["invoke"] = list(bpy.ops.qnav.plan_fly("INVOKE_DEFAULT"))
        return 0.1
    status = scene.qnav.status
    if not state["statuses"] or state["statuses"][-1] != status:
        state["statuses"].append(status)
    if CANCEL and not state["pressed_esc"] and status.startswith("plan"):
        window.event_simulate(type="ESC", value="PRESS")
        state["pressed_esc"] = True
    if status.startswith(("reached", "cancelled")) or "error" in status.lower():
        finish("ended")
        return None
    if time.time() - state["t0"] > 120:
        finish("timeout")
        return None
    return 0.1


bpy.app.timers.register(tick, first_interval=0.5)
