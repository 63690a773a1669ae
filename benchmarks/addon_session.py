"""Run by ``benchmarks/addon.py`` inside Blender (a window on a virtual X screen, or the bpy
module): build a mission's scene with the add-on's builders of the checkout given, then play it
in the 3D View with sync off (every frame drawn, as fast as Blender can) and write JSON.

    blender --factory-startup --python addon_session.py -- ROOT NPZ OUT SECONDS [MODE]

MODE ``objects`` (the default: every part an object, as Plan & Fly draws) or ``overlay`` (the
tree, path, trajectory and shells drawn by the add-on's viewport overlay, as a re-plan draws:
its draw handler registered; the second and third builds fly the first one's drone in place,
as a re-plan does).
"""

import json
import sys
import time
from pathlib import Path

argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
ROOT, NPZ, OUT, SECONDS = Path(argv[0]), argv[1], Path(argv[2]), float(argv[3])
OVERLAY = len(argv) > 4 and argv[4] == "overlay"
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402

try:
    from qnav_core.mission.arrays import MissionArrays
except ImportError:  # a "before" checkout from before qnav_core had its packages
    from qnav_core.arrays import MissionArrays

result: dict = {"stamps": [], "cpu": []}


def build() -> None:
    """Replace the factory scene with the mission's, timed as the add-on builds it (median of
    three builds; each one clears the last)."""
    from blender_addon import draw as builders

    scene = bpy.context.scene
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    if NPZ == "-":  # Blender's own cost: an empty scene playing 2,000 frames
        scene.frame_end = 2000
        result["build_s"] = 0.0
        return
    data = MissionArrays.load(NPZ).to_dict()
    kind = {}
    if OVERLAY:
        from blender_addon import overlay

        overlay.register()  # the draw handler (no gpu call without a window)
        kind = {"as_overlay": True}
    times = []
    for _ in range(3):
        t = time.perf_counter()
        builders.build_scene(scene, data, **kind)
        bpy.context.view_layer.update()  # what the first draw would evaluate
        times.append(time.perf_counter() - t)
    result["build_s"] = sorted(times)[1]
    result["objects"] = len(scene.objects)


def frame_drawn(*_args) -> None:
    result["stamps"].append(time.perf_counter())
    result["cpu"].append(time.process_time())  # every thread's: software GL's drawing too


def play() -> None:
    build()
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    area.spaces[0].shading.color_type = "MATERIAL"
    bpy.context.scene.sync_mode = "NONE"
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.view3d.view_all()
        bpy.app.handlers.frame_change_post.append(frame_drawn)
        bpy.ops.screen.animation_play()
    bpy.app.timers.register(stop, first_interval=SECONDS)


def stop() -> None:
    stamps = result.pop("stamps")[3:]  # the first frames build the draw caches
    cpu = result.pop("cpu")[3:]
    result["cpu_ms"] = 1e3 * (cpu[-1] - cpu[0]) / (len(cpu) - 1) if len(cpu) > 2 else 0.0
    if OVERLAY:
        from blender_addon import overlay

        result["overlay_draws"], result["overlay_error"] = overlay.draws(), overlay.error()
        drawing, building = overlay.draw_seconds()
        result["overlay_ms"] = 1e3 * (drawing - building) / max(overlay.draws(), 1)
        result["overlay_build_ms"] = 1e3 * building
        result["overlay_vertices"] = {k: len(v) for k, v in overlay.STATE.vertices.items()}
    result["fps"] = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 2 else 0.0
    result["frames"] = len(stamps)
    OUT.write_text(json.dumps(result))
    bpy.ops.wm.quit_blender()


if bpy.app.background:  # the bpy module or blender -b: the build time only
    build()
    OUT.write_text(json.dumps({k: v for k, v in result.items() if k not in ("stamps", "cpu")}))
else:
    bpy.app.timers.register(play, first_interval=0.5)
