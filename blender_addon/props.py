"""The scene's qnav settings (a PropertyGroup on ``Scene.qnav``)."""

from __future__ import annotations

from pathlib import Path

import bpy

from qnav_core.planning import PLANNERS
from qnav_core.resources import DEFAULT_MAP
from qnav_core.vehicles import DEFAULT_VEHICLE, vehicle_names

MAPS = Path(__file__).resolve().parent.parent / "maps"
"""The bundled maps: beside the add-on in the repository and in the built extension alike."""


class QnavSettings(bpy.types.PropertyGroup):
    map_path: bpy.props.StringProperty(name="Map", subtype="FILE_PATH",
                                       default=str(MAPS / DEFAULT_MAP))
    use_map_mission: bpy.props.BoolProperty(
        name="Map's start and goal", default=True,
        description="Use the map file's start and goal lines (else the markers below)")
    start: bpy.props.FloatVectorProperty(name="Start", size=3, subtype="TRANSLATION")
    goal: bpy.props.FloatVectorProperty(name="Goal", size=3, subtype="TRANSLATION")
    seed: bpy.props.IntProperty(name="Seed", default=0, min=0)
    planner: bpy.props.EnumProperty(name="Planner", items=[(p, p, "") for p in PLANNERS],
                                    default="informed")
    step: bpy.props.FloatProperty(name="Step", default=0.6, min=0.05, unit="LENGTH")
    margin: bpy.props.FloatProperty(name="Margin", default=0.25, min=0.0, unit="LENGTH")
    time_budget: bpy.props.FloatProperty(name="Time budget", default=1.0, min=0.05, unit="TIME")
    v_max: bpy.props.FloatProperty(name="v max", default=2.0, min=0.1)
    a_max: bpy.props.FloatProperty(name="a max", default=4.0, min=0.1)
    drone: bpy.props.EnumProperty(name="Drone", items=[(v, v, "") for v in vehicle_names()],
                                  default=DEFAULT_VEHICLE)
    draw_tree: bpy.props.BoolProperty(name="Tree", default=True)
    draw_inflated: bpy.props.BoolProperty(name="Inflated", default=True)
    status: bpy.props.StringProperty(name="Status", default="")


CLASSES = (QnavSettings,)


def register() -> None:
    bpy.types.Scene.qnav = bpy.props.PointerProperty(type=QnavSettings)


def unregister() -> None:
    del bpy.types.Scene.qnav
