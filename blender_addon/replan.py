"""Re-plan on change: while the user drags a block (or the boundary, or a marker) a preview of
the path follows the drag, drawn as a viewport overlay; once the drag ends the mission is
re-planned from the one drawn before the edit (``qnav_core.mission.replan``: kept when the
edit does not touch the path, repaired locally when a block cuts it, else planned again) and
drawn at once. A newer change cancels the run under way, so only the last edit's mission is
drawn.

Blender calls ``on_depsgraph_update`` after every change of the scene; it compares a cheap
signature of the map's objects with the last one and, when it changed, marks the edit pending
and starts the timer (``tick``, every ``POLL_S``). The timer starts a preview at most
``PREVIEW_HZ`` times a second while the drag goes on, and the re-plan as soon as it has ended
(``dragging``); it draws what the workers left on the main thread, as Blender requires. The
drawn mission is one undo step (the overlay follows the scene's ``drawn_key`` back and forth
with undo and redo); previews are not (they create no data and leave nothing behind). Without a
window timers never fire: tests call ``start``, ``finish``, ``start_preview`` and
``finish_preview`` themselves.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import bpy
import numpy as np

from qnav_core.mission.run import Mission
from qnav_core.team.run import TeamMission

from . import draw as builders
from . import kernels, names, overlay, redraw, scene_map, work
from .jobs import FlightJob, FlightRun, PreviewRun, warm_in_background

POLL_S = 0.05
"""The timer's period while an edit is pending or a run is under way (s)."""
PREVIEW_HZ = 10.0
"""At most this many previews a second while dragging: each reads the scene's map and re-plans
the cut part of the path in a worker, which must leave the viewport its share of two cores."""
PREVIEW_BUDGET_S = 0.05
"""A preview's planning budget (s): short enough for ``PREVIEW_HZ``, long enough to route
around one moved block on the bundled maps."""
SETTLE_S = 0.3
"""Where Blender cannot say whether a transform is under way (before 4.2, no
``Window.modal_operators``) and no operator was registered since the change began: the edit
counts as ended once nothing has moved for this long (s)."""
WAIT_AT_DROP_S = 0.5
"""How long the timer waits for the re-plan it starts when a drag ends before it lets Blender
go on (s): a kept re-plan (tens of ms) or a repair on a small map (0.2 s) is then drawn in the
same turn of Blender's loop instead of the next, which in a software-GL window is 0.3 s later;
a longer one shows its progress after."""
QUIET_BAR_S = 0.3
"""A re-plan shows its progress (redrawing the sidebars and status bar at every tick) only once
it has run this long (s): each redraw slows Blender's loop, and with it the tick that finds a
short re-plan done (a software-GL window redraws in about 0.3 s)."""
KEPT_MISSIONS = 8
"""Missions remembered by their drawn key, so that undo and redo redraw them without planning."""


@dataclass(frozen=True)
class Drawn:
    """A drawn mission, the signature of the map it was planned on (None: a file's map) and
    whether it was drawn as the overlay (a re-plan's) or as objects (Plan & Fly's)."""

    mission: Mission
    signature: bytes | None
    as_overlay: bool


@dataclass
class _Runs:
    """The watched state: the map's last signature and whether an edit of it is pending, the
    newest run and preview (the only ones that may be drawn: starting another cancels the one
    under way), the missions drawn by key, and times for the windowed benchmark."""

    signature: bytes | None = None
    pending: bool = False
    changed_at: float | None = None
    operators: int | None = None
    """The window manager's last registered operator when the edit began (before 4.2)."""
    changes: int = 0
    """Changes of the map seen so far, and at the timer's last tick (before 4.2: a drag goes on
    while changes keep coming between ticks, however slowly the viewport draws)."""
    changes_at_tick: int = 0
    run: FlightRun | None = None
    run_started: float = 0.0
    """When the newest run started (``time.monotonic``): its progress shows after ``QUIET_BAR_S``."""
    preview: PreviewRun | None = None
    preview_started: float = -1e9
    preview_signature: bytes | None = None
    drawn: OrderedDict = field(default_factory=OrderedDict)
    """Drawn key -> ``Drawn`` (most recent last)."""
    times: dict = field(default_factory=dict)
    """Monotonic times of the last ``drag_ended``, ``previewed`` and ``drawn`` (the harness)."""

    def replace(self, run: FlightRun | None) -> None:
        """Make ``run`` the newest, cancelling the one under way."""
        if self.run is not None:
            self.run.cancel()
        self.run = run

    def remember(self, drawn: Drawn) -> str:
        """Keep ``drawn`` under a new key (returned) for undo, redo and the next edit."""
        key = f"{time.monotonic_ns()}"
        self.drawn[key] = drawn
        while len(self.drawn) > KEPT_MISSIONS:
            self.drawn.popitem(last=False)
        return key


RUNS = _Runs()


def signature() -> bytes:
    """The map's objects as bytes (names, transforms, colours): equal bytes, same map. The
    blocks' transforms and colours are read for all at once (object by object the city's took
    18 ms, at every change of a drag)."""
    blocks, matrices, colors = scene_map.block_arrays()
    objects = [obj for name in (names.BOUNDARY, *names.MARKERS)
               if (obj := bpy.data.objects.get(name)) is not None]
    team = builders.team_markers()
    objects += [obj for name in sorted(team) for obj in team[name].values()]
    parts = [obj.name.encode() + np.array(obj.matrix_world, dtype=np.float32).tobytes()
             + np.array(obj.color, dtype=np.float32).tobytes() for obj in objects]
    listed = b"\0".join(obj.name.encode() for obj in blocks)  # names hold no NUL
    return b"|".join([b"%d" % len(blocks), listed, np.ascontiguousarray(matrices).tobytes(),
                      np.ascontiguousarray(colors).tobytes(), *parts])


def watching(scene: bpy.types.Scene) -> bool:
    settings = getattr(scene, "qnav", None)
    return bool(settings and settings.replan_on_change and work.edits_scene(settings))


def touches_map(depsgraph) -> bool:
    """Whether an update concerns the map's objects (a playing animation's do not: the
    signature, ~15 ms on the city's 1,213 blocks, is then not computed). Objects whose mesh
    changed (Edit Mode) have their box read afresh."""
    if depsgraph is None:
        return True
    touched = False
    part = bpy.data.collections.get(names.MAP_PART)
    in_map = set(part.objects.keys()) if part is not None else set()  # not users_collection:
    # 0.1 s for the city's 1,213 blocks when an update lists them all
    for update in depsgraph.updates:
        block = getattr(update.id, "original", update.id)
        changed = update.is_updated_transform or update.is_updated_geometry
        if isinstance(block, bpy.types.Collection) and block.name == names.MAP_PART:
            touched = True
        elif isinstance(block, bpy.types.Object) and (changed or update.is_updated_shading) and (
                block.name in (names.BOUNDARY, *names.MARKERS)
                or names.team_marker_of(block.name) is not None or block.name in in_map):
            if update.is_updated_geometry:
                scene_map.forget_box(block.name)
            touched = True
        elif isinstance(block, bpy.types.Scene) and changed:  # objects added or deleted
            touched = True
    return touched


@bpy.app.handlers.persistent
def on_depsgraph_update(scene: bpy.types.Scene, depsgraph=None) -> None:
    """Note a change of the map's objects: the edit is pending until it is planned."""
    if not watching(scene) or not touches_map(depsgraph):
        return
    now = signature()
    if now == RUNS.signature:
        return
    first = RUNS.signature is None
    RUNS.signature = now
    if first:  # the scene as it was when watching began: nothing to re-plan yet
        return
    if not RUNS.pending:
        RUNS.operators = _last_operator()
    RUNS.pending, RUNS.changed_at = True, time.monotonic()
    RUNS.times.setdefault("first_change", RUNS.changed_at)
    RUNS.changes += 1
    if now == drawn_signature(scene):  # moved back (Esc): what is drawn is right again
        RUNS.pending = False
        RUNS.replace(None)
        drop_preview()
        return
    if dragging(True) and _preview_due():  # at once, not at the timer's next tick
        start_preview(scene)
    if not bpy.app.timers.is_registered(tick):
        bpy.app.timers.register(tick, first_interval=0.0)


def drawn_signature(scene: bpy.types.Scene) -> bytes | None:
    """The signature of the map the drawn mission was planned on (None: none drawn)."""
    drawn = RUNS.drawn.get(scene.qnav.drawn_key)
    return drawn.signature if drawn is not None else None


def tick() -> float | None:
    """The timer: draw what the workers finished, preview while the drag goes on, re-plan as
    soon as it has ended."""
    scene = bpy.context.scene
    if not watching(scene):
        return None
    if RUNS.preview is not None and not RUNS.preview.alive:
        finish_preview(scene)
    if RUNS.run is not None and not RUNS.run.alive:
        finish(scene)
    moving = RUNS.changes != RUNS.changes_at_tick
    RUNS.changes_at_tick = RUNS.changes
    if RUNS.pending:
        if dragging(moving):
            if _preview_due():
                start_preview(scene)
        else:
            RUNS.times["drag_ended"] = time.monotonic()
            RUNS.pending = False
            start(scene)
            if RUNS.run is not None and RUNS.run.wait(WAIT_AT_DROP_S):
                finish(scene)  # a kept (or quick) re-plan: drawn in this very tick
    busy = RUNS.pending or (RUNS.run is not None) or (RUNS.preview is not None)
    if RUNS.run is not None and time.monotonic() - RUNS.run_started > QUIET_BAR_S:
        redraw.sidebars_and_status()  # the Run panel's bar follows a longer re-plan
    return POLL_S if busy else None


def _preview_due() -> bool:
    return (RUNS.preview is None and RUNS.signature != RUNS.preview_signature
            and time.monotonic() - RUNS.preview_started >= 1.0 / PREVIEW_HZ)


def dragging(moving: bool = False) -> bool:
    """Whether the user is still moving something (a transform: grab, scale, rotate). Blender
    4.2+ says so (``Window.modal_operators``); before, a drag has ended once a new operator was
    registered (the transform's own, when confirmed), or once nothing moved since the last tick
    (``moving``) and for ``SETTLE_S``."""
    manager = bpy.context.window_manager
    if all(hasattr(window, "modal_operators") for window in manager.windows):
        return any(op.bl_idname.startswith("TRANSFORM_OT")
                   for window in manager.windows for op in window.modal_operators)
    if _last_operator() != RUNS.operators:
        return False
    return moving or (RUNS.changed_at is not None
                      and time.monotonic() - RUNS.changed_at < SETTLE_S)


def _last_operator() -> int | None:
    operators = bpy.context.window_manager.operators
    return operators[-1].as_pointer() if len(operators) else None


def _job(scene: bpy.types.Scene, *, noted: bool = True) -> FlightJob | None:
    """The scene's mission as a job, re-planned from the drawn mission where there is one; None
    (the reason in the status) if the scene makes no mission (``noted``: ``work.prepare``)."""
    settings = scene.qnav
    try:
        job = work.prepare(settings, noted=noted)
    except work.AddonError as err:
        settings.status = str(err)
        return None
    drawn = RUNS.drawn.get(settings.drawn_key)
    if drawn is not None and job.team is None:
        job = replace(job, previous=drawn.mission)
    return job


def start(scene: bpy.types.Scene) -> None:
    """Cancel the run under way and start one on the scene's map as it is now."""
    job = _job(scene)
    if job is None:
        RUNS.replace(None)
        return
    run = FlightRun(job, signature=RUNS.signature)
    RUNS.replace(run)
    RUNS.run_started = time.monotonic()
    scene.qnav.status = "re-planning the edited map"
    run.start()


def finish(scene: bpy.types.Scene, timeout: float | None = None) -> dict | None:
    """Wait for the newest run (up to ``timeout`` s) and draw its mission; returns what was
    drawn, or None (still flying, none, cancelled, or failed: its error in the status)."""
    run = RUNS.run
    if run is not None and not run.wait(timeout):
        return None
    RUNS.run = None
    settings = scene.qnav
    if run is None or run.cancelled or run.mission is None:
        if run is not None and run.error:
            settings.status = run.error
        return None
    drop_preview()
    mission = run.mission
    try:
        built = work.draw(scene, settings, mission, as_overlay=True)
        settings.status = built["report"].message
    except work.AddonError as err:
        settings.status = str(err)
        built = None
    settings.last_replan = replan_line(run)
    settings.drawn_key = RUNS.remember(Drawn(mission, run.signature, True))
    warm_in_background(mission)
    RUNS.times["drawn"] = time.monotonic()
    redraw.sidebars_and_status()
    if not bpy.app.background:
        bpy.ops.ed.undo_push(message=names.REPLAN_UNDO)
    return built


def replan_line(run: FlightRun) -> str:
    """The panel's line on what the last re-plan did: "kept: the moved block does not touch
    the path (0.04 s)"."""
    done = run.replanned
    if done is None:
        return "planned again: nothing drawn before to re-plan from"
    reason = done.reason.removeprefix("full plan: ")
    return f"{done.kind}: {reason} ({done.seconds:.2f} s)"


def start_preview(scene: bpy.types.Scene) -> None:
    """Start a preview of the scene's map as it is now (while dragging; nothing if no mission
    is drawn to preview from)."""
    RUNS.preview_started = time.monotonic()
    RUNS.preview_signature = RUNS.signature
    job = _job(scene, noted=False)
    if job is None or not job.incremental:
        return
    run = PreviewRun(job, PREVIEW_BUDGET_S, publish)
    RUNS.preview = run  # before its worker starts: a quick preview (a kept path's cut flags,
    # under a millisecond) publishes itself only as the newest; else the timer's next tick
    # showed it, a frame later
    run.start()


PREVIEW_LOCK = threading.Lock()
"""Held to put a preview in the overlay (the worker, as soon as it is made) or to take it out
(the main thread: the drag ended, Esc, undo), so that a late worker never shows a stale one."""


def publish(run: PreviewRun) -> None:
    """Show ``run``'s preview in the overlay if it is still the newest and the edit still
    pending (called by its worker: the overlay is plain data; the viewport, redrawn at every
    move of a drag, draws it next)."""
    with PREVIEW_LOCK:
        if RUNS.preview is not run or not RUNS.pending or run.preview is None or run.shown:
            return
        shown = run.preview
        overlay.show_preview(shown.path, shown.cut, shown.trajectory,
                             redraw=threading.current_thread() is threading.main_thread())
        run.shown = True
        RUNS.times["previewed"] = time.monotonic()
        RUNS.times.setdefault("first_previewed", RUNS.times["previewed"])
        RUNS.times["previews"] = RUNS.times.get("previews", 0) + 1


def drop_preview() -> None:
    """No preview under way, none shown."""
    with PREVIEW_LOCK:
        RUNS.preview = None
        overlay.clear_preview()


def finish_preview(scene: bpy.types.Scene, timeout: float | None = None) -> bool:
    """Show the finished preview (unless its worker did, or the edit has been planned or undone
    since) and let the next one start; whether one is shown."""
    run = RUNS.preview
    if run is None or not run.wait(timeout):
        return False
    publish(run)
    with PREVIEW_LOCK:
        if RUNS.preview is run:
            RUNS.preview = None
    redraw.views()
    return run.shown


def watch_from_now(scene: bpy.types.Scene) -> None:
    """The scene as it is now counts as planned (after Load Map, or ticking the option); the
    compiled kernels are loaded at the next turn of Blender's loop, so that every Plan & Fly
    and re-plan plans and flies compiled."""
    reset()
    if watching(scene):
        RUNS.signature = signature()
    kernels.preload()


def reset() -> None:
    """Forget the watched state (the add-on disabled, a file loaded)."""
    RUNS.replace(None)
    RUNS.signature = RUNS.changed_at = RUNS.preview_signature = None
    RUNS.pending = False
    RUNS.times.clear()
    drop_preview()


def kept_as_objects(scene: bpy.types.Scene) -> None:
    """Keep as Objects turned the overlay's mission into objects: the same mission, drawn as
    objects from now on (undo brings back the overlay's key, redo this one)."""
    drawn = RUNS.drawn.get(scene.qnav.drawn_key)
    if drawn is not None:
        scene.qnav.drawn_key = RUNS.remember(replace(drawn, as_overlay=False))


def remember_drawn(scene: bpy.types.Scene, mission: Mission | TeamMission) -> None:
    """A mission drawn by Plan & Fly (as objects): the one the next edit re-plans from (a
    team's is not: its drones plan again)."""
    if not isinstance(mission, Mission):
        scene.qnav.drawn_key = ""
        return
    edited = work.edits_scene(scene.qnav)
    scene.qnav.drawn_key = RUNS.remember(Drawn(mission, signature() if edited else None, False))
    warm_in_background(mission)


@bpy.app.handlers.persistent
def on_undo_redo(scene: bpy.types.Scene, *_args) -> None:
    """Undo and redo move the scene's ``drawn_key``: the overlay follows it (a mission no longer
    remembered leaves the overlay empty); a preview never survives them."""
    RUNS.replace(None)
    RUNS.pending = False
    drop_preview()
    drawn = RUNS.drawn.get(scene.qnav.drawn_key)
    if drawn is None or not drawn.as_overlay:
        overlay.clear()  # none drawn, or drawn as objects (which undo brought back)
    else:
        overlay.show_mission(drawn.mission.arrays())
    if watching(scene):
        RUNS.signature = signature()


@bpy.app.handlers.persistent
def on_file_loaded(*_args) -> None:
    """Another .blend opened: nothing of the last file's runs applies (the overlay empties
    itself: ``overlay.on_file_loaded``)."""
    reset()
    RUNS.drawn.clear()


HANDLERS = (("depsgraph_update_post", on_depsgraph_update), ("load_post", on_file_loaded),
            ("undo_post", on_undo_redo), ("redo_post", on_undo_redo))


def register() -> None:
    for name, handler in HANDLERS:
        getattr(bpy.app.handlers, name).append(handler)


def unregister() -> None:
    for name, handler in HANDLERS:
        if handler in getattr(bpy.app.handlers, name):
            getattr(bpy.app.handlers, name).remove(handler)
    if bpy.app.timers.is_registered(tick):
        bpy.app.timers.unregister(tick)
    reset()
