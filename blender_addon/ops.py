"""Operators: thin shells over ``work``. Plan & Fly flies its ``FlightJob`` as a ``FlightRun`` in
a worker thread; a timer hands the run's progress and result to the main thread (Blender's data
may only change there), Esc cancels it. Without a window (``blender -b``, the bpy module) timers
never fire, so it then runs synchronously.

Every operator but Cancel, Frame Map and Play Flight (which change no data: a run, the views,
the playhead) is undoable (``UNDO``: Blender stores the
scene before it, so Ctrl+Z gives back the scene as it was, qnav's objects and the panel's report
with it). Load Map and Clear would
throw away edits of the scene's map: they ask first (from a script: ``discard_edits=True``).
"""

from __future__ import annotations

import math
from pathlib import Path

import bpy
from bpy_extras.io_utils import ExportHelper

from . import compat, kernels, names, overlay, redraw, replan, scene_map, scene_team, views, work
from . import draw as builders
from .draw.bpyutil import box_mesh, link, material
from .jobs import FlightRun


class QNAV_OT_plan_fly(bpy.types.Operator):
    bl_idname = "qnav.plan_fly"
    bl_label = "Plan & Fly"
    bl_description = ("Plan, smooth and fly the mission on the map as the scene shows it, then "
                      "draw it (Esc cancels)")
    bl_options = {"REGISTER", "UNDO"}

    _timer = None
    _run: FlightRun | None = None

    @classmethod
    def poll(cls, context) -> bool:
        return running() is None  # one run at a time: Cancel ends the one under way

    def execute(self, context) -> set[str]:
        kernels.preload()  # once: the compiled planners and flight (in a window: at the next turn)
        try:
            job = work.prepare(context.scene.qnav)
            if bpy.app.background or context.window is None:  # headless: no timers fire
                built = work.draw(context.scene, context.scene.qnav, job.fly())
                self.tell(context, built)
                return {"FINISHED"}
        except work.AddonError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self._run = FlightRun(job).start()
        RUNNING[0] = self._run
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event) -> set[str]:
        run = self._run
        if event.type == "ESC":
            run.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if poll_run(context, run):
            return {"PASS_THROUGH"}
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        return self.ended(context, run)

    def ended(self, context, run: FlightRun) -> set[str]:
        """Draw the run's mission, or report why there is none (cancelled, an error)."""
        try:
            if run.mission is None:
                raise work.AddonError("cancelled" if run.stopped else run.error)
            context.scene.qnav.status = "scene"
            built = work.draw(context.scene, context.scene.qnav, run.mission)
        except work.AddonError as err:
            context.scene.qnav.status = str(err)
            self.report({"ERROR"}, str(err))
            if run.mission is not None and run.mission.flight is not None:
                replan.remember_drawn(context.scene, run.mission)  # drawn: edits re-plan from it
            return {"FINISHED"} if run.mission is not None else {"CANCELLED"}
        context.scene.qnav.status = built["report"].message
        self.tell(context, built)
        return {"FINISHED"}

    def tell(self, context, built: dict) -> None:
        """The verdict in Blender's status bar, and that the scene was planned as edited; the
        mission drawn is the one the next edit re-plans from."""
        replan.remember_drawn(context.scene, built["mission"])
        self.report({"INFO"}, built["report"].message)
        if context.scene.qnav.last_scene_note:
            self.report({"WARNING"}, context.scene.qnav.last_scene_note)


RUNNING: list[FlightRun | None] = [None]
"""Plan & Fly's run under way (its modal operator's; Cancel reaches it here)."""


def poll_run(context, run: FlightRun) -> bool:
    """One tick of Plan & Fly's timer: the run's stage in the status line and the window's
    progress, the sidebar and status bars redrawn. Whether it still flies; once it has ended it
    is no longer Plan & Fly's run under way (its outcome is the caller's to draw)."""
    context.scene.qnav.status = run.text
    if run.alive:
        context.window_manager.progress_update(int(100 * run.fraction))
        redraw.sidebars_and_status(f"qnav {run.text}")
        return True
    if RUNNING[0] is run:
        RUNNING[0] = None
    redraw.sidebars_and_status(None)
    return False


def running() -> FlightRun | None:
    """The mission flying in the background (Plan & Fly's or a re-plan's), if any."""
    for run in (RUNNING[0], replan.RUNS.run):
        if run is not None and run.alive:
            return run
    return None


class QNAV_OT_cancel(bpy.types.Operator):
    bl_idname = "qnav.cancel"
    bl_label = "Cancel"
    bl_description = "Stop the mission under way (nothing is drawn for it)"
    bl_options = {"REGISTER"}  # no undo step: it changes no data

    @classmethod
    def poll(cls, context) -> bool:
        return running() is not None

    def execute(self, context) -> set[str]:
        for run in (RUNNING[0], replan.RUNS.run):
            if run is not None:
                run.cancel()
        return {"FINISHED"}


class _GuardsEdits:
    """Load Map and Clear replace the scene's map: with unsaved edits they ask before."""

    discard_edits: bpy.props.BoolProperty(  # type: ignore[valid-type]
        name="Discard edits", default=False, options={"SKIP_SAVE"},
        description="Go on although the scene's map has edits not saved to its file")

    def invoke(self, context, event) -> set[str]:
        if work.unsaved_edits(context.scene.qnav):
            self.discard_edits = True  # what the user confirms (execute need not compare again)
            return context.window_manager.invoke_confirm(self, event)
        return self.execute(context)

    def refused(self, context) -> bool:
        if self.discard_edits:
            return False
        edits = work.unsaved_edits(context.scene.qnav)
        if edits:
            self.report({"ERROR"}, f"the scene's map has edits not in its file ({edits}): "
                        "Save Map first, or confirm to discard them")
        return bool(edits)


class QNAV_OT_load_map(_GuardsEdits, bpy.types.Operator):
    bl_idname = "qnav.load_map"
    bl_label = "Load Map"
    bl_description = "Draw the map file only (replaces the scene's map)"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context) -> set[str]:
        if self.refused(context):
            return {"CANCELLED"}
        try:
            work.load_map(context.scene, context.scene.qnav)
        except work.AddonError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        note = views.foreign_note(context.scene)
        if note:  # the factory startup's cube looks like a block: say so, once
            self.report({"INFO"}, note)
            context.scene.qnav.status = note
        replan.watch_from_now(context.scene)
        return {"FINISHED"}


class QNAV_OT_clear(_GuardsEdits, bpy.types.Operator):
    bl_idname = "qnav.clear"
    bl_label = "Clear"
    bl_description = "Remove everything qnav drew (and nothing else)"
    bl_options = {"REGISTER", "UNDO"}

    def invoke(self, context, event) -> set[str]:
        """Always ask: Clear removes the map, the flight and the edits of the scene's map."""
        edits = work.unsaved_edits(context.scene.qnav)
        self.discard_edits = True  # what the user confirms
        message = (f"The scene's map has edits not saved ({edits})" if edits
                   else "Remove the map, the path and the flight qnav drew")
        return compat.confirm(context.window_manager, self, event, "Clear qnav's drawing?",
                              message, "Clear")

    def execute(self, context) -> set[str]:
        if self.refused(context):
            return {"CANCELLED"}
        builders.clear(context.scene)
        overlay.clear()
        context.scene.qnav.drawn_key = ""  # nothing drawn to re-plan from
        return {"FINISHED"}


class QNAV_OT_keep_objects(bpy.types.Operator):
    bl_idname = "qnav.keep_objects"
    bl_label = "Keep as Objects"
    bl_description = ("Turn the re-planned mission drawn over the viewport (tree, path, "
                      "trajectory, shells) into objects, for a render or the saved file")
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context) -> bool:
        return overlay.mission() is not None

    def execute(self, context) -> set[str]:
        try:
            work.keep_objects(context.scene, context.scene.qnav)
        except work.AddonError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        replan.kept_as_objects(context.scene)
        return {"FINISHED"}


class QNAV_OT_add_block(bpy.types.Operator):
    bl_idname = "qnav.add_block"
    bl_label = "Add Block"
    bl_description = "Add a 1 m block to the scene's map at the 3D cursor"
    bl_options = {"REGISTER", "UNDO"}

    size: bpy.props.FloatVectorProperty(  # type: ignore[valid-type]
        name="Size", size=3, default=(1.0, 1.0, 1.0), min=0.001, subtype="XYZ",
        description="The new block's edges along X, Y and Z (m)")

    def execute(self, context) -> set[str]:
        if not scene_map.has_scene_map():
            self.report({"ERROR"}, "no map in the scene: Load Map first")
            return {"CANCELLED"}
        part = builders.collection(context.scene, "map")
        rgba = scene_map.default_color()
        mesh = bpy.data.meshes.get(names.NEW_BLOCK_MESH)  # new blocks share one grey cube
        if mesh is None or not mesh.get(names.TAG):
            mesh = box_mesh(names.NEW_BLOCK_MESH)
            mesh.materials.append(material("block new", rgba))
        obj = link(bpy.data.objects.new(names.NEW_BLOCK, mesh), part)
        obj.location = context.scene.cursor.location
        obj.scale = self.size
        obj.color = rgba
        obj[names.ROLE] = names.ROLE_BLOCK
        for other in context.selected_objects:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        return {"FINISHED"}


class QNAV_OT_add_drone(bpy.types.Operator):
    bl_idname = "qnav.add_drone"
    bl_label = "Add Drone"
    bl_description = ("Add a start (sphere) and goal (cube) for one more drone, in its colour: "
                      "the scene then flies as a team (the first pair is the mission's own)")
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context) -> set[str]:
        try:
            name = scene_team.add_drone(context.scene)
        except scene_map.SceneMapError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        start = bpy.data.objects.get(names.team_marker("start", name))
        if start is not None:
            for other in context.selected_objects:
                other.select_set(False)
            start.select_set(True)
            context.view_layer.objects.active = start
        self.report({"INFO"}, f"added {name}: drag its sphere (start) and cube (goal)")
        return {"FINISHED"}


class QNAV_OT_save_map(bpy.types.Operator, ExportHelper):
    bl_idname = "qnav.save_map"
    bl_label = "Save Map"
    bl_description = ("Write the scene's map (blocks, boundary, start, goal, margin) to a file: "
                      "course text, or JSON for a .json name; a team's marker pairs go to "
                      "NAME.team.csv beside it")
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".txt"
    filter_glob: bpy.props.StringProperty(default="*.txt;*.json", options={"HIDDEN"})  # type: ignore[valid-type]
    replace_team: bpy.props.BoolProperty(  # type: ignore[valid-type]
        name="Replace team file", default=False, options={"SKIP_SAVE"},
        description="Replace a team file beside the map that is not this scene's own (it is "
                    "kept as NAME.bak)")

    def invoke(self, context, event) -> set[str]:
        self.filepath = scene_map.suggested_path(work.bpy_path(context.scene.qnav.map_path))
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def check(self, context) -> bool:
        return False  # keep the user's extension (.txt or .json) as typed

    def execute(self, context) -> set[str]:
        settings = context.scene.qnav
        try:
            written, backup, team = scene_team.save_map_and_team(settings, self.filepath,
                                                                 self.replace_team)
        except scene_map.SceneMapError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        kept = f" (the file before is {backup.name})" if backup else ""
        also = f" and the team in {team.name}" if team is not None else ""
        self.report({"INFO"}, f"saved {Path(written).name}{kept}{also}")
        return {"FINISHED"}


class QNAV_OT_jump_to_collision(bpy.types.Operator):
    bl_idname = "qnav.jump_to_collision"
    bl_label = "Jump to Collision"
    bl_description = "Put the timeline on the frame of the last mission's first collision"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context) -> bool:
        return not math.isnan(context.scene.qnav.last_collision_time)

    def execute(self, context) -> set[str]:
        scene = context.scene
        frame = scene.frame_start + round(scene.qnav.last_collision_time * scene.render.fps
                                          / scene.render.fps_base)
        scene.frame_set(min(frame, scene.frame_end))
        return {"FINISHED"}


class QNAV_OT_frame_map(bpy.types.Operator):
    bl_idname = "qnav.frame_map"
    bl_label = "Frame Map"
    bl_description = "Point every 3D view at the map, far enough to see it whole"
    bl_options = {"REGISTER"}  # a view, not data: no undo step

    @classmethod
    def poll(cls, context) -> bool:
        part = bpy.data.collections.get(names.MAP_PART)
        return part is not None and len(part.objects) > 0

    def execute(self, context) -> set[str]:
        return {"FINISHED"} if views.frame_map() else {"CANCELLED"}


class QNAV_OT_play_flight(bpy.types.Operator):
    bl_idname = "qnav.play_flight"
    bl_label = "Play Flight"
    bl_description = "Play the drawn flight from its start"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context) -> bool:
        return views.flight_range() is not None

    def execute(self, context) -> set[str]:
        views.play_flight(context.scene)
        return {"FINISHED"}


CLASSES = (QNAV_OT_plan_fly, QNAV_OT_cancel, QNAV_OT_load_map, QNAV_OT_clear, QNAV_OT_keep_objects,
           QNAV_OT_add_block,
           QNAV_OT_add_drone, QNAV_OT_save_map, QNAV_OT_jump_to_collision, QNAV_OT_frame_map,
           QNAV_OT_play_flight)
