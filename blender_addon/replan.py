"""Re-plan on change: shortly after the user stops moving, scaling, adding or deleting a block
(or the boundary, or a marker), the mission runs again in a worker thread and the drawing
updates. A newer change cancels the run under way (a ``FlightRun``: it stops at its next
progress report), so only the last edit's mission is drawn.

Blender calls ``on_depsgraph_update`` after every change of the scene; it compares a cheap
signature of the map's objects with the last one and, when it changed, (re)starts a quiet-time
timer. The timer (``tick``) starts the run once nothing has moved for ``QUIET_S`` and then polls
it; the drawing happens on the main thread, as Blender requires, and is pushed on the undo
stack. A re-plan draws the tree, path, trajectory and shells as the viewport overlay
(``overlay``) and flies the drone's existing objects: no data-blocks per edit (Keep as Objects
makes them objects for a render or the saved file). Without a window timers never fire: tests
call ``start`` and ``finish`` themselves.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import bpy
import numpy as np

from . import draw as builders
from . import names, redraw, scene_map, work
from .jobs import FlightRun

QUIET_S = 0.6
"""How long nothing must move before the mission runs again (s): longer than the gaps between
a drag's updates, short enough to feel immediate."""
POLL_S = 0.1


@dataclass
class _Runs:
    """The watched state: the map's last signature, when it last changed, and the newest run
    (the only one that may be drawn: starting another or resetting cancels it)."""

    signature: bytes | None = None
    changed_at: float | None = None
    run: FlightRun | None = None

    def replace(self, run: FlightRun | None) -> None:
        """Make ``run`` the newest, cancelling the one under way."""
        if self.run is not None:
            self.run.cancel()
        self.run = run


RUNS = _Runs()


def signature() -> bytes:
    """The map's objects as bytes (names, transforms, colours): equal bytes, same map."""
    objects = scene_map.block_objects()
    for name in (names.BOUNDARY, *names.MARKERS):
        if (obj := bpy.data.objects.get(name)) is not None:
            objects.append(obj)
    team = builders.team_markers()
    objects += [obj for name in sorted(team) for obj in team[name].values()]
    parts = [obj.name.encode() + np.array(obj.matrix_world, dtype=np.float32).tobytes()
             + np.array(obj.color, dtype=np.float32).tobytes() for obj in objects]
    return b"|".join(parts)


def watching(scene: bpy.types.Scene) -> bool:
    settings = getattr(scene, "qnav", None)
    return bool(settings and settings.replan_on_change and work.edits_scene(settings))


def touches_map(depsgraph) -> bool:
    """Whether an update concerns the map's objects (a playing animation's do not: the
    signature, ~15 ms on the city's 1,213 blocks, is then not computed)."""
    if depsgraph is None:
        return True
    for update in depsgraph.updates:
        block = getattr(update.id, "original", update.id)
        changed = update.is_updated_transform or update.is_updated_geometry
        if isinstance(block, bpy.types.Collection) and block.name == names.MAP_PART:
            return True
        if isinstance(block, bpy.types.Object) and (changed or update.is_updated_shading) and (
                block.name in (names.BOUNDARY, *names.MARKERS)
                or names.team_marker_of(block.name) is not None
                or any(c.name == names.MAP_PART for c in block.users_collection)):
            return True
        if isinstance(block, bpy.types.Scene) and changed:  # objects added or deleted
            return True
    return False


@bpy.app.handlers.persistent
def on_depsgraph_update(scene: bpy.types.Scene, depsgraph=None) -> None:
    """Note a change of the map's objects and (re)start the quiet-time timer."""
    if not watching(scene) or not touches_map(depsgraph):
        return
    now = signature()
    if now == RUNS.signature:
        return
    first = RUNS.signature is None
    RUNS.signature = now
    if first:  # the scene as it was when watching began: nothing to re-plan yet
        return
    RUNS.changed_at = time.monotonic()
    if not bpy.app.timers.is_registered(tick):
        bpy.app.timers.register(tick, first_interval=QUIET_S)


def tick() -> float | None:
    """The timer: start the run once things are quiet, then poll it and draw its result."""
    scene = bpy.context.scene
    if RUNS.changed_at is not None:
        waited = time.monotonic() - RUNS.changed_at
        if waited < QUIET_S:
            return QUIET_S - waited
        RUNS.changed_at = None
        start(scene)
    if RUNS.run is not None and RUNS.run.alive or dragging():
        redraw.sidebars_and_status()  # the Run panel's bar follows the re-plan
        return POLL_S
    finish(scene)
    redraw.sidebars_and_status()
    return None


def dragging() -> bool:
    """Whether the user is still moving something (a transform: grab, scale, rotate): the
    drawing waits for its end (``Window.modal_operators`` is Blender 4.2+; older ones draw at
    once)."""
    return any(op.bl_idname.startswith("TRANSFORM_OT")
               for window in bpy.context.window_manager.windows
               for op in getattr(window, "modal_operators", ()))


def start(scene: bpy.types.Scene) -> None:
    """Cancel the run under way and start one on the scene's map as it is now."""
    settings = scene.qnav
    try:
        job = work.prepare(settings)
    except work.AddonError as err:
        RUNS.replace(None)
        settings.status = str(err)
        return
    RUNS.replace(FlightRun(job))
    settings.status = "re-planning the edited map"
    RUNS.run.start()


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
    try:
        built = work.draw(scene, settings, run.mission, as_overlay=True)
        settings.status = built["report"].message
    except work.AddonError as err:
        settings.status = str(err)
        built = None
    RUNS.signature = signature()
    if not bpy.app.background:
        bpy.ops.ed.undo_push(message=names.REPLAN_UNDO)
    return built


def watch_from_now(scene: bpy.types.Scene) -> None:
    """The scene as it is now counts as planned (after Load Map, or ticking the option)."""
    reset()
    if watching(scene):
        RUNS.signature = signature()


def reset() -> None:
    """Forget the watched state (the add-on disabled, a file loaded)."""
    RUNS.replace(None)
    RUNS.signature = RUNS.changed_at = None


@bpy.app.handlers.persistent
def on_file_loaded(*_args) -> None:
    """Another .blend opened: nothing of the last file's runs applies."""
    reset()


def register() -> None:
    bpy.app.handlers.depsgraph_update_post.append(on_depsgraph_update)
    bpy.app.handlers.load_post.append(on_file_loaded)


def unregister() -> None:
    if on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(on_depsgraph_update)
    if on_file_loaded in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(on_file_loaded)
    if bpy.app.timers.is_registered(tick):
        bpy.app.timers.unregister(tick)
    reset()
