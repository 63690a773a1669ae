"""Redrawing what shows a run's progress: Blender redraws a region only when told, and a worker
thread's progress changes no data it watches, so every tick of the poll tags qnav's sidebar and
the status bar of every window."""

from __future__ import annotations

import bpy


def sidebars_and_status(text: str | None = None) -> int:
    """Tag every 3D View's sidebar (all qnav panels) and every window's status bar for redraw;
    ``text`` goes on the status bar (None gives it back to Blender). Returns how many regions
    were tagged (0 without a window)."""
    tagged = 0
    wm = bpy.context.window_manager
    for window in getattr(wm, "windows", ()):
        screen = window.screen
        if screen is None:
            continue
        for area in screen.areas:
            if area.type == "STATUSBAR":
                area.tag_redraw()
                tagged += 1
            elif area.type == "VIEW_3D":
                for region in area.regions:
                    if region.type == "UI":
                        region.tag_redraw()
                        tagged += 1
        workspace = getattr(window, "workspace", None)
        if workspace is not None and not bpy.app.background:
            workspace.status_text_set(text)  # sets and redraws the window's status bar
    return tagged


def views() -> int:
    """Tag every 3D View's main region for redraw (an overlay changed: Blender draws it only
    when the region is redrawn); returns how many were tagged (0 without a window)."""
    tagged = 0
    for window in getattr(bpy.context.window_manager, "windows", ()):
        for area in (window.screen.areas if window.screen is not None else ()):
            if area.type == "VIEW_3D":
                area.tag_redraw()
                tagged += 1
    return tagged
