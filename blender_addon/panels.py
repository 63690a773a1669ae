"""The 3D View sidebar, tab "qnav": one collapsible sub-panel per step of the work, in its order
(Map, Mission & Planner, Vehicle & Wind, Show, Run, Report), so that a first-time user reads
down the column and a returning one folds away what is set.

The draw functions take only a layout and the scene's settings (``draw_*``), so that tests can
draw every panel without a window.
"""

from __future__ import annotations

import math

import bpy

from . import compat, layers, ops, work
from .jobs import FlightRun
from .options import mission_settings
from .report import report_lines

MISSION_SETTINGS = ("planner", "step", "time_budget", "seed", "v_max", "a_max", "yaw", "margin")
"""The Mission & Planner panel's settings; the others (drone, wind, gusts) are the vehicle's."""


class _QnavPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "qnav"


class VIEW3D_PT_qnav(_QnavPanel, bpy.types.Panel):
    """The tab's top: what qnav is doing now (its sub-panels hold the rest)."""

    bl_label = "qnav"

    def draw(self, context) -> None:
        draw_status(self.layout, context.scene.qnav)


class _Child(_QnavPanel):
    bl_parent_id = "VIEW3D_PT_qnav"


class VIEW3D_PT_qnav_map(_Child, bpy.types.Panel):
    bl_label = "Map"

    def draw(self, context) -> None:
        draw_map(self.layout, context.scene.qnav)


class VIEW3D_PT_qnav_mission(_Child, bpy.types.Panel):
    bl_label = "Mission & Planner"

    def draw(self, context) -> None:
        draw_mission(self.layout, context.scene.qnav)


class VIEW3D_PT_qnav_vehicle(_Child, bpy.types.Panel):
    bl_label = "Vehicle & Wind"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context) -> None:
        draw_vehicle(self.layout, context.scene.qnav)


class VIEW3D_PT_qnav_show(_Child, bpy.types.Panel):
    bl_label = "Show"

    def draw(self, context) -> None:
        draw_show(self.layout, context.scene.qnav)


class VIEW3D_PT_qnav_run(_Child, bpy.types.Panel):
    bl_label = "Run"

    def draw(self, context) -> None:
        draw_run(self.layout, context.scene.qnav, ops.running())


class VIEW3D_PT_qnav_report(_Child, bpy.types.Panel):
    bl_label = "Report"

    @classmethod
    def poll(cls, context) -> bool:
        return bool(context.scene.qnav.last_status)

    def draw(self, context) -> None:
        draw_report(self.layout, context.scene.qnav, ops.running())


def draw_status(layout, s) -> None:
    """One line: the run under way or the last one's verdict (the Report panel has the rest)."""
    if s.status:
        layout.label(text=s.status, icon="INFO")
    else:
        layout.label(text="Load a map, then Plan & Fly", icon="INFO")


def draw_map(layout, s) -> None:
    layout.prop(s, "map_choice", text="")
    layout.prop(s, "map_path", text="File")
    layout.prop(s, "team_path", text="Team")
    row = layout.row(align=True)
    row.operator("qnav.load_map", icon="IMPORT")
    row.operator("qnav.save_map", icon="EXPORT")
    row = layout.row(align=True)
    row.operator("qnav.add_block", icon="CUBE")
    row.operator("qnav.add_drone", icon="EMPTY_SINGLE_ARROW")


def draw_setting(layout, s, spec, default) -> None:
    """One setting; a default of None (the margin) gets its "Map's margin" tick box first."""
    if default is None:
        layout.prop(s, f"use_{spec.name}", text=f"Map's {spec.name.replace('_', ' ')}",
                    invert_checkbox=True)
        sub = layout.row()
        sub.active = getattr(s, f"use_{spec.name}")
        sub.prop(s, spec.name)
    else:
        layout.prop(s, spec.name)


def draw_mission(layout, s) -> None:
    layout.use_property_split = True
    layout.use_property_decorate = False
    layout.prop(s, "use_map_mission")
    if not s.use_map_mission:
        col = layout.column(align=True)
        col.prop(s, "start")
        col.prop(s, "goal")
    col = layout.column(align=True)
    for spec, default in mission_settings():
        if spec.name in MISSION_SETTINGS:
            draw_setting(col, s, spec, default)


def draw_vehicle(layout, s) -> None:
    layout.use_property_split = True
    layout.use_property_decorate = False
    col = layout.column(align=True)
    for spec, default in mission_settings():
        if spec.name not in MISSION_SETTINGS:
            draw_setting(col, s, spec, default)


def draw_show(layout, s) -> None:
    grid = layout.grid_flow(columns=2, even_columns=True, align=True)
    for prop, _, _ in layers.LAYERS.values():
        grid.prop(s, prop, toggle=True)
    layout.operator("qnav.keep_objects", icon="OUTLINER_OB_CURVE")  # greyed without an overlay
    layout.separator()
    row = layout.row()
    row.alignment = "RIGHT"
    row.operator("qnav.clear", icon="TRASH")  # apart from the rest: it asks first


def draw_run(layout, s, run: FlightRun | None = None) -> None:
    """Plan & Fly (greyed while a run goes) and Cancel (greyed while none does); during a run
    its progress bar, with the stage and its own total."""
    if run is not None:
        compat.progress(layout, run.fraction, run.text)
    row = layout.row(align=True)
    row.scale_y = 1.4
    row.operator("qnav.plan_fly", icon="PLAY")
    row.operator("qnav.cancel", icon="CANCEL", text="Cancel" if run is not None else "")
    layout.prop(s, "replan_on_change")
    row = layout.row(align=True)
    row.operator("qnav.frame_map", icon="ZOOM_ALL")
    row.operator("qnav.play_flight", icon="PLAY")


def draw_report(layout, s, run: FlightRun | None = None) -> None:
    """The last mission's report: its verdict and the numbers a user checks first (greyed under
    "Running..." while a new run goes: it is about to be replaced)."""
    box = layout.box()
    current = work.report_is_current(s)
    box.active = current and run is None  # greyed once the settings have changed
    if run is not None:
        box.label(text="Running...", icon="SORTTIME")
    box.label(text=f"Last mission: {s.last_status}",
              icon="CHECKMARK" if s.last_status == "success" else "ERROR")
    if not current:
        box.label(text="Out of date: the settings changed since", icon="TIME")
    for line in (s.last_team.split("\n") if s.last_team else report_lines(s)):
        box.label(text=line)
    if s.last_map:
        box.label(text=f"Map: {s.last_map}", icon="FILE")
    if s.last_made_with:
        box.label(text=s.last_made_with)
    if s.last_scene_note:
        box.label(text=s.last_scene_note, icon="INFO")
    if s.last_replan and s.replan_on_change:
        box.label(text=f"Re-plan: {s.last_replan}", icon="FILE_REFRESH")
    if not math.isnan(s.last_collision_time):
        box.operator("qnav.jump_to_collision", icon="TIME",
                     text=f"Jump to first collision ({s.last_collision_time:.2f} s)")


CLASSES = (VIEW3D_PT_qnav, VIEW3D_PT_qnav_map, VIEW3D_PT_qnav_mission, VIEW3D_PT_qnav_vehicle,
           VIEW3D_PT_qnav_show, VIEW3D_PT_qnav_run, VIEW3D_PT_qnav_report)
