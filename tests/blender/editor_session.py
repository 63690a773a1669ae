"""Run inside a windowed Blender (see test_editor_window.py): load a map through the operator,
turn on Re-plan on change, move a block with Blender's own translate operator as a drag would,
and let Blender's event loop (the depsgraph handler, the quiet-time timer, the worker thread)
re-plan; then undo the re-plan step. Writes what happened as JSON."""

import json
import sys
import time
from pathlib import Path

argv = sys.argv[sys.argv.index("--") + 1 :]
ROOT, MAP, OUT = Path(argv[0]), argv[1], Path(argv[2])
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402

import blender_addon  # noqa: E402
from blender_addon import scene_map  # noqa: E402

blender_addon.register()
scene = bpy.context.scene
scene.qnav.map_path = MAP
state = {"phase": "load", "t0": time.time(), "statuses": []}


def finish(outcome: str) -> None:
    OUT.write_text(json.dumps({**state, "outcome": outcome}))
    bpy.ops.wm.quit_blender()


def view3d():
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return bpy.context.temp_override(window=window, area=area, region=region)


def tick():
    try:
        return step()
    except Exception as err:  # noqa: BLE001 - written for the test to show, then quit
        finish(f"error: {type(err).__name__}: {err}")
        return None


def step():
    if time.time() - state["t0"] > 150:
        finish("timeout")
        return None
    status = scene.qnav.status
    if not state["statuses"] or state["statuses"][-1] != status:
        state["statuses"].append(status)
    if state["phase"] == "load":
        with view3d():
            state["load"] = list(bpy.ops.qnav.load_map("INVOKE_DEFAULT"))
        # A click stores an undo step for an UNDO operator; a script's call does not, so the
        # session stores the steps a user's clicks and drag would have.
        bpy.ops.ed.undo_push(message="Load Map")
        scene.qnav.replan_on_change = True
        block = bpy.data.objects["qnav block 0"]
        state["block_x_before"] = block.location.x
        for obj in bpy.context.selected_objects:
            obj.select_set(False)
        block.select_set(True)
        bpy.context.view_layer.objects.active = block
        with view3d():
            state["translate"] = list(bpy.ops.transform.translate(value=(0.4, 0.0, 0.0)))
        bpy.ops.ed.undo_push(message="Move")
        state["phase"] = "wait"
        state["moved_at"] = time.time()
        return 0.1
    if state["phase"] == "wait" and scene.qnav.last_status:
        state["replanned_after_s"] = time.time() - state["moved_at"]
        state["last_status"] = scene.qnav.last_status
        state["drone"] = "qnav drone" in bpy.data.objects
        state["block_x_after"] = bpy.data.objects["qnav block 0"].location.x
        state["edits"] = scene_map.differences(scene_map.scene_map(scene.qnav), MAP)
        bpy.ops.ed.undo()  # Ctrl+Z: back to the moved block before the re-plan drew
        state["after_undo_drone"] = "qnav drone" in bpy.data.objects
        state["after_undo_block_x"] = bpy.data.objects["qnav block 0"].location.x
        bpy.ops.ed.undo()  # and again: the block where the file has it
        state["after_second_undo_block_x"] = bpy.data.objects["qnav block 0"].location.x
        finish("ended")
        return None
    return 0.1


bpy.app.timers.register(tick, first_interval=0.5)
