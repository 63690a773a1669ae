"""The scene's qnav settings (a PropertyGroup on ``Scene.qnav``).

The mission's properties are derived from ``MissionOptions``' settings (``qnav_core.base.settings``,
listed by ``options.mission_settings``): each has the setting's name, default, range, choices and
help, so that the add-on cannot disagree with the command line. A setting whose default is None
(the margin: the map's own line) gets a ``use_<name>`` switch: off means None. Reading them back
into options is ``options``' job, so that the work never imports these properties.
"""

from __future__ import annotations

from typing import Any

import bpy

from qnav_core.base.resources import default_map_path
from qnav_core.base.settings import Setting

from . import layers, map_choice, replan, words
from .options import NOT_REPORTED, mission_settings


def setting_property(spec: Setting, default: Any) -> Any:
    """The Blender property of one setting (its label, tooltip and subtype: ``words``)."""
    label = words.label(spec)
    description = words.tooltip(spec, default)
    allowed = spec.allowed()
    if allowed is not None:
        return bpy.props.EnumProperty(name=label, description=description, default=default,
                                      items=[(c, c, "") for c in allowed])
    value = default if default is not None else spec.ui_start()
    limits = {}
    if spec.minimum is not None:
        limits["min"] = spec.minimum
    if spec.maximum is not None:
        limits["max"] = spec.maximum
    if spec.integer:
        return bpy.props.IntProperty(name=label, description=description, default=value,
                                     **{k: int(v) for k, v in limits.items()})
    subtype = words.subtype(spec)[0]  # the subtype carries the unit (a bare unit= warns)
    if spec.size > 1:
        return bpy.props.FloatVectorProperty(name=label, description=description, size=spec.size,
                                             default=value, subtype=subtype, **limits)
    return bpy.props.FloatProperty(name=label, description=description, default=value,
                                   subtype=subtype, **limits)


def _watch_from_now(settings, _context) -> None:
    """Ticking Re-plan on change: the scene as it is now is the one already planned."""
    replan.watch_from_now(settings.id_data)


def _annotations() -> dict[str, Any]:
    props: dict[str, Any] = {
        "map_path": bpy.props.StringProperty(
            name="Map", subtype="FILE_PATH", default=str(default_map_path()),
            description="The map file to load and fly: course text, or a JSON world"),
        "team_path": bpy.props.StringProperty(
            name="Team", subtype="FILE_PATH", default="",
            description="A team file (a header name,sx,sy,sz,gx,gy,gz[,drone] and a line per "
                        "drone): Plan & Fly then flies every drone of it in its own colour. "
                        "Empty: one drone, or the team of the scene's marker pairs"),
        "use_map_mission": bpy.props.BoolProperty(
            name="Map's start and goal", default=True,
            description="Use the map file's start and goal lines (else the markers below)"),
        "start": bpy.props.FloatVectorProperty(
            name="Start", size=3, subtype="TRANSLATION",
            description="Where the flight starts (the red sphere; dragging it sets this)"),
        "goal": bpy.props.FloatVectorProperty(
            name="Goal", size=3, subtype="TRANSLATION",
            description="Where the flight ends (the green sphere; dragging it sets this)"),
    }
    props["map_choice"] = map_choice.prop()
    for spec, default in mission_settings():
        props[spec.name] = setting_property(spec, default)
        if default is None:
            props[f"use_{spec.name}"] = bpy.props.BoolProperty(
                name=f"Set {spec.name.replace('_', ' ')}", default=False,
                description=words.switch_tooltip(spec))
    props.update(layers.properties())
    props.update(_run_and_report())
    return props


def _run_and_report() -> dict[str, Any]:
    """The run's status and the last mission's report, as the Run and Report panels show them."""
    return dict(
        status=bpy.props.StringProperty(
            name="Status", default="", description="What the last or running mission is doing"),
        replan_on_change=bpy.props.BoolProperty(
            name="Re-plan on change", default=False, update=_watch_from_now,
            description="While a block, the boundary or a marker is dragged, preview the path; "
                        "once it is dropped, re-plan from the drawn mission and fly again (in the "
                        "background; a newer change cancels the run)"),
        last_replan=bpy.props.StringProperty(
            name="Last re-plan", default="",
            description="What the last re-plan on change did: kept the path, repaired it "
                        "locally, or planned again, and why"),
        drawn_key=bpy.props.StringProperty(
            name="Drawn mission", default="", options={"HIDDEN"},
            description="Which remembered mission the scene shows (undo and redo move it, "
                        "and the overlay follows)"),
        last_status=bpy.props.StringProperty(
            name="Last status", default="", description="The last mission's verdict"),
        last_message=bpy.props.StringProperty(
            name="Last report", default="", description="The last mission's verdict in words"),
        last_path_length=bpy.props.FloatProperty(
            name="Path length (m)", default=NOT_REPORTED,
            description="Length of the last mission's planned path (NaN: not reached)"),
        last_flight_time=bpy.props.FloatProperty(
            name="Flight time (s)", default=NOT_REPORTED,
            description="Seconds the last mission flew (NaN: not reached)"),
        last_tracking_rms=bpy.props.FloatProperty(
            name="Tracking RMS (m)", default=NOT_REPORTED,
            description="Root mean square distance between the flown and planned positions "
                        "(NaN: not reached)"),
        last_min_clearance=bpy.props.FloatProperty(
            name="Min clearance (m)", default=NOT_REPORTED,
            description="Closest the flight came to a block (NaN: not reached)"),
        last_collision_time=bpy.props.FloatProperty(
            name="First collision (s)", default=NOT_REPORTED,
            description="Seconds of flight to the first collision (NaN: none)"),
        last_margin=bpy.props.FloatProperty(
            name="Margin (m)", default=NOT_REPORTED,
            description="The margin the last mission was judged at (NaN: not reached)"),
        last_map=bpy.props.StringProperty(
            name="Map flown", default="", description="The map file of the last mission"),
        last_made_with=bpy.props.StringProperty(
            name="Made with", default="", description="The key settings of the last mission"),
        last_fingerprint=bpy.props.StringProperty(
            name="Made from", default="",
            description="The settings and map file the last mission was made from (to tell "
                        "when the report is out of date)"),
        last_team=bpy.props.StringProperty(
            name="Team report", default="",
            description="The last team's drones, closest pair and each drone's verdict, a line "
                        "each (empty: the last mission was one drone's)"),
        last_scene_note=bpy.props.StringProperty(
            name="Scene note", default="",
            description="How the planned scene differed from its map file"),
    )


QnavSettings = type("QnavSettings", (bpy.types.PropertyGroup,), {
    "__annotations__": _annotations(),
    "__doc__": "qnav's settings of a scene: the map, the mission's options, what to draw.",
})

CLASSES = (QnavSettings,)


def register() -> None:
    bpy.types.Scene.qnav = bpy.props.PointerProperty(type=QnavSettings)


def unregister() -> None:
    del bpy.types.Scene.qnav
