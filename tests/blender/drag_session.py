"""Run inside a windowed Blender started with ``--enable-event-simulate`` (see
test_drag_window.py and benchmarks/addon.py): load a map, Plan & Fly, turn on Re-plan on change,
then drag with Blender's own translate operator driven by simulated events (G, an axis, mouse
moves, the exact distance typed, Enter), as a user's hand would, once per re-plan kind:

- ``kept``: a block far from the path moved a little further away;
- ``repaired``: a block moved onto the middle of the path's longest segment;
- ``full``: the start marker moved (nothing of the old plan holds).

Blender's event loop does the rest (the depsgraph handler, the timer, the workers, the overlay's
draw handler). For each drag the session writes when the drag started and ended, when the first
preview and the mission were drawn, what the overlay holds against the mission's path, how
many data-blocks the previews created, the viewport's frame times while dragging, and Esc's
trace; then quits. Times are ``time.monotonic`` seconds.

    blender --factory-startup --enable-event-simulate --python drag_session.py -- ROOT MAP OUT
"""

import json
import sys
import time
from pathlib import Path

argv = sys.argv[sys.argv.index("--") + 1 :]
ROOT, MAP, OUT = Path(argv[0]), argv[1], Path(argv[2])
KINDS = argv[3].split(",") if len(argv) > 3 else ["kept", "repaired", "full"]
ESC = argv[4] if len(argv) > 4 else "esc"
"""``esc``: end with an Esc in the middle of a drag (``no-esc``: not; the benchmark's runs)."""
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import blender_addon  # noqa: E402
from blender_addon import replan, scene_map, work  # noqa: E402

try:  # the code before live editing (1242278, benchmarks/addon.py's "before") has no overlay
    from blender_addon import overlay  # noqa: E402
except ImportError:
    overlay = None

blender_addon.register()
scene = bpy.context.scene
scene.qnav.map_path = MAP
state = {"t0": time.monotonic(), "drags": [], "errors": []}
frames: list[float] = []
KEYS = {"-": "MINUS", ".": "PERIOD", **{str(d): w for d, w in enumerate(
    ("ZERO", "ONE", "TWO", "THREE", "FOUR", "FIVE", "SIX", "SEVEN", "EIGHT", "NINE"))}}
DATA = ("objects", "meshes", "curves", "materials", "actions")


def counts() -> dict:
    return {kind: len(getattr(bpy.data, kind)) for kind in DATA}


def view():
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return window, area, region


def press(key: str, text: str = "") -> None:
    window, area, _ = view()
    x, y = area.x + area.width // 2, area.y + area.height // 2
    window.event_simulate(type=key, value="PRESS", unicode=text or None, x=x, y=y)
    window.event_simulate(type=key, value="RELEASE", x=x, y=y)


def mouse(dx: int) -> None:
    window, area, _ = view()
    window.event_simulate(type="MOUSEMOVE", value="NOTHING",
                          x=area.x + area.width // 2 + dx, y=area.y + area.height // 2)


def watch(scene_, depsgraph=None) -> None:
    if "esc_log" in state:
        now = replan.signature()
        state["esc_log"].append([round(time.monotonic() - state["t0"], 3), now == replan.RUNS.signature,
                                 now == replan.drawn_signature(scene), replan.RUNS.pending,
                                 replan.RUNS.preview is not None, list(bpy.context.active_object.location)])


def frame_drawn() -> None:
    frames.append(time.monotonic())


MISSION: list = []
"""The code before live editing: the last mission drawn (its re-plan's run, or Plan & Fly's)."""


def path_now() -> np.ndarray:
    if overlay is None:
        return MISSION[-1].plan.waypoints
    drawn = replan.RUNS.drawn.get(scene.qnav.drawn_key)
    return drawn.mission.plan.waypoints


def drawn_waypoints() -> np.ndarray:
    """The waypoints the mission's path is drawn through (``mission.npz``'s: the trajectory's
    own, long legs split, where it has one)."""
    if overlay is None:
        return np.zeros((0, 3))
    drawn = replan.RUNS.drawn.get(scene.qnav.drawn_key)
    return drawn.mission.arrays()["waypoints"] if drawn is not None else np.zeros((0, 3))


def times() -> dict:
    """The re-plan's times (``RUNS.times``); before live editing, "drawn" once the re-plan's
    status gave way to its mission's message, seen from this session's own polling."""
    if overlay is not None:
        return replan.RUNS.times
    status = scene.qnav.status
    if "re-planning" in status:
        OLD["replanning"] = True
    elif OLD.get("replanning") and "drawn" not in OLD:
        OLD["drawn"] = time.monotonic()
    run = getattr(replan.RUNS, "run", None)
    if run is not None and run.mission is not None:
        MISSION[-1:] = [run.mission]
    return OLD


OLD: dict = {}


def overlay_drawn() -> dict:
    return overlay.drawn() if overlay is not None else {}


def moved_box(box: np.ndarray, axis: int, value: float) -> np.ndarray:
    out = box.copy()
    out[[axis, axis + 3]] += value
    return out


def cuts(box: np.ndarray, waypoints: np.ndarray, margin: float) -> bool:
    """Whether the box grown by ``margin`` meets a segment of the path (dense samples)."""
    t = np.linspace(0.0, 1.0, 200)[:, None, None]
    points = (waypoints[:-1] + t * (waypoints[1:] - waypoints[:-1])).reshape(-1, 3)
    inside = np.all((points > box[:3] - margin) & (points < box[3:] + margin), axis=1)
    return bool(inside.any())


def choose(kind: str) -> tuple[str, int, float]:
    """The object, axis and distance of the drag for ``kind``."""
    if kind == "full":
        return "qnav start", 0, 0.3
    edited = scene_map.scene_map(scene.qnav)
    blocks = scene_map.block_objects()
    path = path_now()
    margin = float(getattr(scene.qnav, "last_margin", 0.3)) + 0.2
    ends = np.array([path[0], path[-1]])
    if kind == "kept":
        far = np.argsort([-np.linalg.norm(path - box.reshape(2, 3).mean(0), axis=1).min()
                          for box in edited.blocks])
        for i in far:
            for axis in (0, 1):
                for value in (0.5, -0.5):
                    if not cuts(moved_box(edited.blocks[i], axis, value), path, margin + 0.5):
                        return blocks[i].name, axis, value
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    k = int(np.argmax(lengths))
    middle = (path[k] + path[k + 1]) / 2
    centres = edited.blocks.reshape(-1, 2, 3).mean(axis=1)
    for i in np.argsort(np.linalg.norm(centres - middle, axis=1)):
        for axis in (0, 1, 2):
            value = round(float(middle[axis] - centres[i, axis]), 2)
            box = moved_box(edited.blocks[i], axis, value)
            near_end = np.all((ends > box[:3] - margin - 0.5) & (ends < box[3:] + margin + 0.5),
                              axis=1).any()
            if (cuts(box, path, 0.0) and not near_end
                    and np.all(box[:3] >= edited.boundary[:3]) and np.all(box[3:] <= edited.boundary[3:])):
                return blocks[i].name, axis, value
    raise RuntimeError("no block to move onto the path")


def select(obj) -> None:
    for other in bpy.context.selected_objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def set_up():
    """Close the splash, Load Map, Plan & Fly, and turn on Re-plan on change."""
    yield 1.0
    press("ESC")  # the splash
    yield 0.3
    with bpy.context.temp_override(window=view()[0], area=view()[1], region=view()[2]):
        state["load"] = list(bpy.ops.qnav.load_map("INVOKE_DEFAULT"))
    bpy.ops.ed.undo_push(message="Load Map")
    t = time.monotonic()
    built = work.plan_and_fly(scene, scene.qnav)
    MISSION.append(built["mission"])
    if overlay is not None:
        replan.remember_drawn(scene, built["mission"])
    state["plan_fly_s"] = time.monotonic() - t
    bpy.ops.ed.undo_push(message="Plan & Fly")
    scene.qnav.replan_on_change = True
    bpy.types.SpaceView3D.draw_handler_add(frame_drawn, (), "WINDOW", "POST_PIXEL")
    yield 0.5


def drag_once(kind: str):
    """One drag of ``kind``: G, the axis, mouse moves (previews), the exact distance typed,
    Enter; then wait for the drawn mission and record it."""
    name, axis, value = choose(kind)
    obj = bpy.data.objects[name]
    select(obj)
    yield 0.3
    before_drag, frames_from = counts(), len(frames)
    drag = {"kind": kind, "object": name, "axis": axis, "value": value,
            "from": list(obj.location), "path_before": path_now().tolist(),
            "started": time.monotonic()}
    times().clear()
    press("G", "g")
    press("XYZ"[axis], "xyz"[axis])
    for step in range(1, 9):
        mouse(12 * step)
        yield 0.1
    yield from until(lambda: times().get("previews", 0) >= 3 or overlay is None, 10.0)
    drag["previews"] = times().get("previews", 0)
    span = times().get("previewed", 0.0) - times().get("first_previewed", 0.0)
    drag["previews_per_s"] = (drag["previews"] - 1) / span if span > 0 else None
    drag["first_preview_s"] = (times()["first_previewed"] - drag["started"]
                               if "first_previewed" in times() else None)
    drag["first_preview_qnav_s"] = (times()["first_previewed"] - times()["first_change"]
                                    if "first_previewed" in times() else None)
    drag["preview_data"] = {k: v - before_drag[k] for k, v in counts().items()}
    drag["preview_points"] = (overlay_drawn().get("preview", np.zeros((0, 3)))).tolist()
    for char in f"{value:g}":
        press(KEYS[char], char)
    target = np.array(drag["from"])
    target[axis] += value
    yield from until(lambda: np.allclose(obj.location, target, atol=1e-4), 20.0)
    yield 0.2  # the typed distance is where the drag ends: let the last previews go
    drag["ended"] = time.monotonic()
    press("RET")
    yield from until(lambda: "drawn" in times(), 60.0)
    drag.update(drawn_s=times().get("drawn", np.nan) - drag["ended"],
                drag_ended_s=times().get("drag_ended", np.nan) - drag["ended"],
                to=list(obj.location), replan=getattr(scene.qnav, "last_replan", ""),
                status=scene.qnav.last_status, mission_path=path_now().tolist(),
                drawn_waypoints=drawn_waypoints().tolist(),
                overlay_path=overlay_drawn().get("path", np.zeros((0, 3))).tolist(),
                preview_left="preview" in overlay_drawn(),
                margin=float(getattr(scene.qnav, "last_margin", np.nan)),
                box=(scene_map._world_box(obj).tolist() if name.startswith("qnav block")
                     else None))
    if overlay is not None and scene.qnav.drawn_key in replan.RUNS.drawn:
        report = replan.RUNS.drawn[scene.qnav.drawn_key].mission.report
        drag["stages"] = {key: getattr(report, key) for key in (
            "planning_time_s", "trajectory_time_s", "simulation_wall_time_s")}
    during = np.diff(frames[frames_from:])
    drag["frame_ms"] = ([float(np.median(during) * 1e3), float(during.max() * 1e3)]
                        if len(during) else None)
    state["drags"].append(drag)
    yield 0.5


def esc_drag():
    """Esc in the middle of a drag: the block goes back, and nothing of the preview stays."""
    obj = bpy.data.objects[state["drags"][0]["object"]]
    select(obj)
    yield 0.3
    state["esc_log"] = []
    bpy.app.handlers.depsgraph_update_post.append(watch)
    before, data = list(obj.location), counts()
    press("G", "g")
    press("X", "x")
    for step in range(1, 6):
        mouse(15 * step)
        yield 0.1
    yield from until(lambda: not np.allclose(before, list(obj.location), atol=1e-6), 10.0)
    yield from until(lambda: "preview" in overlay_drawn(), 10.0)
    state["esc_previewed"] = "preview" in overlay_drawn()
    press("ESC")
    yield from until(lambda: np.allclose(before, list(obj.location), atol=1e-6), 10.0)
    yield 0.5
    state["esc"] = {"back": np.allclose(before, list(obj.location), atol=1e-6),
                    "preview_left": "preview" in overlay_drawn(),
                    "data": {k: v - data[k] for k, v in counts().items()},
                    "pending": replan.RUNS.pending}


def empty_drag():
    """Blender's own frame time while dragging: the factory cube, no map, no add-on drawing."""
    yield 1.0
    press("ESC")  # the splash
    yield 0.5
    bpy.types.SpaceView3D.draw_handler_add(frame_drawn, (), "WINDOW", "POST_PIXEL")
    select(bpy.data.objects["Cube"])
    frames_from = len(frames)
    press("G", "g")
    press("X", "x")
    for step in range(1, 9):
        mouse(12 * step)
        yield 0.1
    yield 1.0
    press("RET")
    during = np.diff(frames[frames_from:])
    state["drags"].append({"kind": "empty", "frame_ms": [float(np.median(during) * 1e3),
                                                         float(during.max() * 1e3)]})


def steps():
    """The session as a generator of waits (s) between its steps, driven by a timer."""
    if MAP == "-":
        yield from empty_drag()
        return
    yield from set_up()
    for kind in KINDS:
        yield from drag_once(kind)
    if overlay is not None and "esc" in ESC:
        yield from esc_drag()


def until(condition, timeout: float):
    """Wait (yielding to Blender's loop) until ``condition()`` holds or ``timeout`` s passed."""
    end = time.monotonic() + timeout
    while not condition() and time.monotonic() < end:
        yield 0.02


SESSION = steps()


def tick():
    try:
        return next(SESSION)
    except StopIteration:
        finish("ended")
    except Exception as err:  # noqa: BLE001 - written for the test to show, then quit
        import traceback

        finish(f"error: {type(err).__name__}: {err} {traceback.format_exc()[-600:]}")
    return None


def finish(outcome: str) -> None:
    OUT.write_text(json.dumps({**state, "outcome": outcome}))
    bpy.ops.wm.quit_blender()


bpy.app.timers.register(tick, first_interval=0.5)
