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
from qnav_core.cli.arguments import help_text

from . import replan
from .options import NOT_REPORTED, mission_settings

BLENDER_UNITS = {"m": "LENGTH", "s": "TIME", "m/s": "VELOCITY", "m/s^2": "ACCELERATION"}
"""Setting units as Blender's property units (so the UI shows them in the scene's units)."""


def setting_property(spec: Setting, default: Any) -> Any:
    """The Blender property of one setting."""
    label = spec.name.replace("_", " ").capitalize()
    description = help_text(spec, default)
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
    unit = BLENDER_UNITS.get(spec.unit, "NONE")
    if spec.size > 1:
        return bpy.props.FloatVectorProperty(name=label, description=description, size=spec.size,
                                             default=value, unit=unit, **limits)
    return bpy.props.FloatProperty(name=label, description=description, default=value, unit=unit,
                                   **limits)


def _watch_from_now(settings, _context) -> None:
    """Ticking Re-plan on change: the scene as it is now is the one already planned."""
    replan.watch_from_now(settings.id_data)


def _annotations() -> dict[str, Any]:
    props: dict[str, Any] = {
        "map_path": bpy.props.StringProperty(name="Map", subtype="FILE_PATH",
                                             default=str(default_map_path())),
        "use_map_mission": bpy.props.BoolProperty(
            name="Map's start and goal", default=True,
            description="Use the map file's start and goal lines (else the markers below)"),
        "start": bpy.props.FloatVectorProperty(name="Start", size=3, subtype="TRANSLATION"),
        "goal": bpy.props.FloatVectorProperty(name="Goal", size=3, subtype="TRANSLATION"),
    }
    for spec, default in mission_settings():
        props[spec.name] = setting_property(spec, default)
        if default is None:
            props[f"use_{spec.name}"] = bpy.props.BoolProperty(
                name=f"Set {spec.name.replace('_', ' ')}", default=False,
                description=f"Off: {spec.default_help(None)}")
    props.update(
        draw_tree=bpy.props.BoolProperty(name="Tree", default=True),
        draw_inflated=bpy.props.BoolProperty(name="Inflated", default=True),
        status=bpy.props.StringProperty(name="Status", default=""),
        replan_on_change=bpy.props.BoolProperty(
            name="Re-plan on change", default=False, update=_watch_from_now,
            description="Shortly after a block, the boundary or a marker stops moving, plan and "
                        "fly again (in the background; a newer change cancels the run)"),
        last_status=bpy.props.StringProperty(name="Last status", default=""),
        last_message=bpy.props.StringProperty(name="Last report", default=""),
        last_path_length=bpy.props.FloatProperty(name="Path length (m)", default=NOT_REPORTED),
        last_flight_time=bpy.props.FloatProperty(name="Flight time (s)", default=NOT_REPORTED),
        last_tracking_rms=bpy.props.FloatProperty(name="Tracking RMS (m)", default=NOT_REPORTED),
        last_min_clearance=bpy.props.FloatProperty(name="Min clearance (m)",
                                                   default=NOT_REPORTED),
        last_collision_time=bpy.props.FloatProperty(
            name="First collision (s)", default=NOT_REPORTED,
            description="Seconds of flight to the first collision (NaN: none)"),
        last_scene_note=bpy.props.StringProperty(
            name="Scene note", default="",
            description="How the planned scene differed from its map file"),
    )
    return props


QnavSettings = type("QnavSettings", (bpy.types.PropertyGroup,), {
    "__annotations__": _annotations(),
    "__doc__": "qnav's settings of a scene: the map, the mission's options, what to draw.",
})

CLASSES = (QnavSettings,)


def register() -> None:
    bpy.types.Scene.qnav = bpy.props.PointerProperty(type=QnavSettings)


def unregister() -> None:
    del bpy.types.Scene.qnav
