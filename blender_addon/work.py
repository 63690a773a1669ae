"""The add-on's work as plain functions: what the operators run, and what tests call directly
(in the ``bpy`` module timers never fire, so nothing here may depend on one)."""

from __future__ import annotations

import numpy as np

from qnav_core.errors import QnavError
from qnav_core.maps import read_map
from qnav_core.margins import resolve_margins
from qnav_core.mission import Mission, MissionOptions, run_mission
from qnav_core.results import Status
from qnav_core.vehicles import load_vehicle

from . import draw as builders
from .props import options_from_settings


class AddonError(Exception):
    """A problem to report in Blender's info area, as one line."""


def mission_options(settings) -> MissionOptions:
    """The mission's options from the scene's properties; AddonError if one is out of range."""
    try:
        return options_from_settings(settings)
    except QnavError as err:
        raise AddonError(str(err)) from None


def map_arrays(path: str, options: MissionOptions) -> dict:
    """The map's arrays as the builders take them, inflated at the mission's judged margin."""
    try:
        m = read_map(path)
        margin = resolve_margins(options.margin, m, load_vehicle(options.flight.drone)).judged
    except QnavError as err:
        raise AddonError(str(err)) from None
    return {"boundary": m.boundary, "blocks": m.blocks, "colors": m.colors,
            "margin": np.array(margin), "start": m.start, "goal": m.goal}


def mission_points(settings, data: dict) -> tuple:
    """Start and goal: the map's own lines, or (unticked) the settings, updated from the
    spheres if the user dragged them."""
    if settings.use_map_mission:
        return data.get("start"), data.get("goal")
    dragged = builders.marker_positions()
    if "start" in dragged:
        settings.start = dragged["start"]
    if "goal" in dragged:
        settings.goal = dragged["goal"]
    return tuple(settings.start), tuple(settings.goal)


def load_map(scene, settings) -> dict:
    """Just the map and its start and goal spheres; raises AddonError on a bad map."""
    data = map_arrays(bpy_path(settings.map_path), mission_options(settings))
    start, goal = mission_points(settings, data)
    builders.clear(scene)
    built = builders.build_map(scene, data, inflated=settings.draw_inflated)
    builders.build_cameras(scene, data)
    builders.build_markers(scene, start, goal)
    return built


def prepare(settings) -> tuple:
    """Read everything the mission needs from Blender (main thread only): (path, options,
    start, goal). Raises AddonError on a bad map, before anything changes."""
    path = bpy_path(settings.map_path)
    options = mission_options(settings)
    data = map_arrays(path, options)
    start, goal = mission_points(settings, data)
    return path, options, start, goal


def fly(path: str, options: MissionOptions, start, goal, progress=None) -> Mission:
    """The mission itself: no Blender data touched, so it may run in a worker thread."""
    return run_mission(path, options, start=start, goal=goal, progress=progress)


def draw(scene, settings, mission) -> dict:
    """Build the mission's scene (main thread); raises AddonError if the mission failed."""
    if mission.status != Status.SUCCESS:
        raise AddonError(f"{mission.status}: {mission.report.message}")
    built = builders.build_scene(scene, mission.arrays(), tree=settings.draw_tree,
                                 inflated=settings.draw_inflated)
    built.update(report=mission.report, mission=mission)
    return built


def plan_and_fly(scene, settings, progress=None) -> dict:
    """Prepare, fly and draw, synchronously (what Plan & Fly does, without the thread)."""
    return draw(scene, settings, fly(*prepare(settings), progress=progress))


def bpy_path(path: str) -> str:
    """Blender's relative paths (//...) made absolute."""
    import bpy

    return bpy.path.abspath(path)
