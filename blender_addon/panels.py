"""The 3D View sidebar panel, tab "qnav"."""

from __future__ import annotations

import bpy

from .props import mission_settings


class VIEW3D_PT_qnav(bpy.types.Panel):
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "qnav"
    bl_label = "qnav"

    def draw(self, context) -> None:
        layout = self.layout
        s = context.scene.qnav
        layout.prop(s, "map_path")
        layout.prop(s, "use_map_mission")
        if not s.use_map_mission:
            layout.prop(s, "start")
            layout.prop(s, "goal")
        col = layout.column(align=True)
        for spec, default in mission_settings():
            if default is None:
                row = col.row(align=True)
                row.prop(s, f"use_{spec.name}", text="")
                sub = row.row(align=True)
                sub.active = getattr(s, f"use_{spec.name}")
                sub.prop(s, spec.name)
            else:
                col.prop(s, spec.name)
        row = layout.row(align=True)
        row.prop(s, "draw_tree")
        row.prop(s, "draw_inflated")
        layout.operator("qnav.plan_fly", icon="PLAY")
        layout.prop(s, "replan_on_change")
        row = layout.row(align=True)
        row.operator("qnav.load_map")
        row.operator("qnav.save_map")
        row = layout.row(align=True)
        row.operator("qnav.add_block", icon="CUBE")
        row.operator("qnav.clear")
        if s.status:
            layout.label(text=s.status)
        if s.last_status:
            self.draw_report(layout.box(), s)

    @staticmethod
    def draw_report(box, s) -> None:
        """The last mission's report: its verdict and the numbers a user checks first."""
        box.label(text=f"Last mission: {s.last_status}",
                  icon="CHECKMARK" if s.last_status == "success" else "ERROR")
        for label, value, unit in (("Path length", s.last_path_length, "m"),
                                   ("Flight time", s.last_flight_time, "s"),
                                   ("Tracking RMS", s.last_tracking_rms * 100, "cm"),
                                   ("Min clearance", s.last_min_clearance, "m")):
            shown = f"{value:.2f} {unit}" if value == value and value >= -1e9 and (
                label == "Min clearance" or value >= 0) else "-"
            box.label(text=f"{label}: {shown}")
        if s.last_collision_time >= 0:
            box.operator("qnav.jump_to_collision", icon="TIME",
                         text=f"Jump to first collision ({s.last_collision_time:.2f} s)")


CLASSES = (VIEW3D_PT_qnav,)
