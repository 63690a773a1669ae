"""Run inside a windowed Blender (see test_window_tour.py): the first-time user's tour, step by
step, with a screenshot of the whole window at each (start, loaded, running, flown, mid-flight,
top camera) and what can be measured there written as JSON: where the map's corners fall in the
3D view after Load Map, what the sidebar said during the run, which camera objects exist before
and after a re-plan, and the frames the timeline shows."""

import json
import sys
import threading
import time
from pathlib import Path

argv = sys.argv[sys.argv.index("--") + 1 :]
ROOT, MAP, OUT, SHOTS = Path(argv[0]), argv[1], Path(argv[2]), Path(argv[3])
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402
from bpy_extras.view3d_utils import location_3d_to_region_2d  # noqa: E402
from mathutils import Vector  # noqa: E402

import blender_addon  # noqa: E402
from blender_addon import names  # noqa: E402
from blender_addon.jobs import FlightRun  # noqa: E402

# The "running" screenshot is taken while the mission's thread waits at its first flight report
# (Blender 3.4's screenshot crashed, once in two, with that thread computing beside it).
reached, resume = threading.Event(), threading.Event()
_report = FlightRun._progress


def _held_report(self, fraction: float, text: str) -> None:
    _report(self, fraction, text)
    if text.startswith("flight") and not reached.is_set():
        reached.set()
        resume.wait(60)


FlightRun._progress = _held_report
blender_addon.register()
scene = bpy.context.scene
scene.qnav.map_path = MAP
# A budget a busy machine can plan in (at 1 s a machine at load 13 drew 6 samples and found no
# path); the planner stops by itself once the path stops shortening, so it costs nothing idle.
scene.qnav.time_budget = 10.0
SHOTS.mkdir(parents=True, exist_ok=True)
state = {"steps": [], "statuses": [], "t0": time.time(), "phase": "start", "shots": {}}


def window_and_view():
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return window, area, region


def shot(name: str) -> None:
    """The whole window as a PNG (Blender's own screenshot of its window)."""
    window, area, _ = window_and_view()
    path = SHOTS / f"{len(state['shots']) + 1}_{name}.png"
    with bpy.context.temp_override(window=window, area=area):
        bpy.ops.screen.screenshot(filepath=str(path))
    state["shots"][name] = str(path)


def corners_on_screen() -> list:
    """Where the map boundary's 8 corners fall in the 3D view's region (pixels), and its size."""
    window, area, region = window_and_view()
    boundary = bpy.data.objects[names.BOUNDARY]
    r3d = area.spaces.active.region_3d
    points = [location_3d_to_region_2d(region, r3d, boundary.matrix_world @ Vector(c))
              for c in boundary.bound_box]
    return {"points": [None if p is None else [p.x, p.y] for p in points],
            "width": region.width, "height": region.height,
            "sidebar": max((r.width for r in area.regions if r.type == "UI"), default=0)}


def timeline_frames():
    """The frames the first timeline shows, left and right edge of its view."""
    window = bpy.context.window_manager.windows[0]
    for area in window.screen.areas:
        if area.type == "DOPESHEET_EDITOR":
            region = next(r for r in area.regions if r.type == "WINDOW")
            left = region.view2d.region_to_view(0, 0)[0]
            right = region.view2d.region_to_view(region.width, 0)[0]
            return [left, right]
    return None


def cameras() -> dict:
    return {view: (obj.as_pointer() if (obj := bpy.data.objects.get(names.camera(view))) else None)
            for view in ("oblique", "top")}


def finish(outcome: str) -> None:
    OUT.write_text(json.dumps({**state, "outcome": outcome, "seconds": time.time() - state["t0"]}))
    bpy.ops.wm.quit_blender()


def invoke(operator: str) -> list:
    window, area, _ = window_and_view()
    with bpy.context.temp_override(window=window, area=area):
        return list(getattr(bpy.ops.qnav, operator)("INVOKE_DEFAULT"))


def begin() -> tuple[str, float]:
    """As a user begins: the splash clicked away, the sidebar opened (its qnav tab where the
    Blender can choose it: 3.4 cannot)."""
    window, area, _ = window_and_view()
    window.event_simulate(type="ESC", value="PRESS")
    window.event_simulate(type="ESC", value="RELEASE")
    area.spaces.active.show_region_ui = True
    return "sidebar", 0.5


def open_tab() -> tuple[str, float]:
    _, area, _ = window_and_view()
    ui = next(r for r in area.regions if r.type == "UI")
    if hasattr(ui, "active_panel_category"):
        ui.active_panel_category = "qnav"
    area.tag_redraw()
    return "start shot", 0.5


def load() -> tuple[str, float]:
    shot("start")
    state["load"] = invoke("load_map")
    return "loaded", 0.5


def plan_and_fly() -> tuple[str, float]:
    state["corners"] = corners_on_screen()
    shot("loaded")
    state["cameras_before"] = cameras()
    state["plan"] = invoke("plan_fly")
    return "running", 0.1


def running() -> tuple[str, float]:
    status = scene.qnav.status
    if reached.is_set() and not resume.is_set():
        if status.startswith("flight"):  # the panel shows the held report: its picture
            shot("running")
            state["running_shot"] = status
            resume.set()
        return "running", 0.2
    return ("flown" if status.startswith("reached") or "error" in status.lower()
            else "running"), 0.2


def flown() -> tuple[str, float]:
    shot("flown")
    state["cameras_after"] = cameras()
    state["timeline"] = timeline_frames()
    state["frames"] = [scene.frame_start, scene.frame_end]
    scene.frame_set((scene.frame_start + scene.frame_end) // 2)
    return "mid-flight", 0.5


def mid_flight() -> tuple[str, float]:
    shot("mid-flight")
    _, area, _ = window_and_view()
    scene.camera = bpy.data.objects[names.camera("top")]
    area.spaces.active.region_3d.view_perspective = "CAMERA"
    return "top camera", 0.5


def top_camera() -> tuple[str, float]:
    shot("top camera")
    return "done", 0.0


PHASES = {"start": begin, "sidebar": open_tab, "start shot": load, "loaded": plan_and_fly,
          "running": running, "flown": flown, "mid-flight": mid_flight, "top camera": top_camera}


def tick():
    """One step of the tour (Blender's timer calls it until it returns None)."""
    phase = state["phase"]
    state["steps"].append(phase)
    status = scene.qnav.status
    if not state["statuses"] or state["statuses"][-1] != status:
        state["statuses"].append(status)
    if time.time() - state["t0"] > 240:
        finish(f"timeout in {phase}")
        return None
    state["phase"], interval = PHASES[phase]()
    if state["phase"] == "done":
        finish("ended")
        return None
    return interval


bpy.app.timers.register(tick, first_interval=1.0)
