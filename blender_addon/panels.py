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
        row = layout.row(align=True)
        row.operator("qnav.load_map")
        row.operator("qnav.clear")
        if s.status:
            layout.label(text=s.status)


CLASSES = (VIEW3D_PT_qnav,)
