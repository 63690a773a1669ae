"""The add-on's work as plain functions: what the operators run, and what tests call directly
(in the ``bpy`` module timers never fire, so nothing here may depend on one)."""

from __future__ import annotations

import numpy as np

from qnav_core.maps import MapError, read_map
from qnav_core.mission import Mission, MissionOptions, run_mission

from . import scene as builders


class QnavError(Exception):
    """A problem to report in Blender's info area, as one line."""


def mission_options(settings) -> MissionOptions:
    return MissionOptions(seed=settings.seed, planner=settings.planner, step=settings.step,
                          margin=settings.margin, time_budget=settings.time_budget,
                          v_max=settings.v_max, a_max=settings.a_max, drone=settings.drone)


def map_arrays(path: str, margin: float) -> dict:
    try:
        m = read_map(path)
    except MapError as err:
        raise QnavError(str(err)) from None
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
    """Just the map and its start and goal spheres; raises QnavError on a bad map."""
    data = map_arrays(bpy_path(settings.map_path), settings.margin)
    start, goal = mission_points(settings, data)
    builders.clear(scene)
    built = builders.build_map(scene, data, inflated=settings.draw_inflated)
    builders.build_cameras(scene, data)
    builders.build_markers(scene, start, goal)
    return built


def prepare(settings) -> tuple:
    """Read everything the mission needs from Blender (main thread only): (path, options,
    start, goal). Raises QnavError on a bad map, before anything changes."""
    path = bpy_path(settings.map_path)
    data = map_arrays(path, settings.margin)
    start, goal = mission_points(settings, data)
    return path, mission_options(settings), start, goal


def fly(path: str, options: MissionOptions, start, goal, progress=None) -> Mission:
    """The mission itself: no Blender data touched, so it may run in a worker thread."""
    return run_mission(path, options, start=start, goal=goal, progress=progress)


def draw(scene, settings, mission) -> dict:
    """Build the mission's scene (main thread); raises QnavError if the mission failed."""
    if mission.status != "success":
        raise QnavError(f"{mission.status}: {mission.report.get('message', '')}")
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
