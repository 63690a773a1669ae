"""The add-on's work as plain functions: what the operators run, and what tests call directly
(in the ``bpy`` module timers never fire, so nothing here may depend on one).

``prepare`` reads a ``FlightJob`` from the scene (main thread), the job flies anywhere
(``FlightJob.fly``, or a ``FlightRun`` in a worker thread), and ``draw`` turns its mission into
the scene (main thread again)."""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import bpy
import numpy as np

from qnav_core.base.errors import QnavError
from qnav_core.base.settings import parameters
from qnav_core.mission.results import Status
from qnav_core.mission.run import MissionOptions
from qnav_core.team.roster import Roster, read_roster
from qnav_core.team.run import TeamMission
from qnav_core.vehicles import load_vehicle
from qnav_core.world.maps import Map, read_map
from qnav_core.world.margins import resolve_margins

from . import draw as builders
from . import kept_cameras, kernels, layers, names, overlay, scene_map, scene_team, views
from . import report as reports
from .jobs import FlightJob, Progress
from .options import NOT_REPORTED, options_from_settings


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
            "margin": np.array(margin), "start": m.start, "goal": m.goal, "map": m}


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
    path = bpy_path(settings.map_path)
    data = map_arrays(path, mission_options(settings))
    start, goal = mission_points(settings, data)
    pairs = team_file_pairs(settings) if settings.team_path else None  # read before clearing
    overlay.clear()
    with kept_cameras.kept(scene):  # a user looking through qnav's camera stays in it
        builders.clear(scene)
        built = builders.build_map(scene, data, inflated=settings.draw_inflated)
        builders.build_cameras(scene, data)
    builders.build_markers(scene, start, goal)
    m = data["map"]
    scene_map.remember_mission(m.start, m.goal, m.margin, path)
    if pairs is not None:
        builders.build_team_markers(scene, pairs, bpy_path(settings.team_path))
    layers.apply(settings)
    views.frame_map()
    return built


def team_file_pairs(settings) -> list:
    """The panel's team file as marker pairs (name, start, goal, its drone where the file names
    another than the panel's); AddonError, one line, if it does not read as a team file."""
    try:
        roster = read_roster(bpy_path(settings.team_path), settings.drone)
    except QnavError as err:
        raise AddonError(str(err)) from None
    return [(m.name, m.start, m.goal, m.drone if m.drone != settings.drone else None)
            for m in roster.members]


def unsaved_edits(settings) -> str:
    """How the scene's map (and its team's marker pairs) differ from their files ("" if they
    do not or there is none)."""
    if not scene_map.has_scene_map():
        return ""
    try:
        edited = scene_map.scene_map(settings)
        team = scene_team.differences(settings.drone)
    except scene_map.SceneMapError as err:
        return str(err)
    found = [scene_map.differences(edited, bpy_path(settings.map_path)), team]
    return ", ".join(part for part in found if part)


def edits_scene(settings) -> bool:
    """Whether Plan & Fly plans the scene's map (drawn from this file) rather than the file."""
    boundary = bpy.data.objects.get(names.BOUNDARY)
    return boundary is not None and boundary.get(names.SOURCE) == bpy_path(settings.map_path)


def prepare(settings, *, noted: bool = True) -> FlightJob:
    """Read everything the mission needs from Blender (main thread only) as a job. The map is
    the scene's as edited once it is drawn from this file (the job's note then says how it
    differs from the file; ``noted`` False: no note, as a drag's preview needs none and the
    comparison reads the file), else the file. Raises AddonError on a bad map or scene,
    before anything changes."""
    path = bpy_path(settings.map_path)
    options = mission_options(settings)
    team = team_to_fly(settings, options)
    if team is not None:
        return team_job(settings, options, team)
    if edits_scene(settings):
        try:
            edited = scene_map.scene_map(settings)
        except QnavError as err:
            raise AddonError(str(err)) from None
        changed = scene_map.differences(edited, path) if noted else ""
        note = (f"{SCENE_NOTE}: {changed} unlike {Path(path).name} (Save Map keeps the edits)"
                if changed else "")
        start, goal = (None, None) if settings.use_map_mission else mission_points(settings, {})
        needs_points(settings, edited.start, edited.goal, edited.source)
        return FlightJob(edited, options, start, goal, note)
    data = map_arrays(path, options)
    start, goal = mission_points(settings, data)
    needs_points(settings, start, goal, path)
    return FlightJob(path, options, start, goal)


def team_to_fly(settings, options: MissionOptions) -> str | Roster | None:
    """The team Plan & Fly flies: the scene's marker pairs (unless the panel names another
    team file than the one they were drawn from), else the panel's team file, else None (one
    drone). AddonError on pairs that make no team (a marker without its partner)."""
    path = bpy_path(settings.team_path) if settings.team_path else ""
    if scene_team.has_team() and (not path or scene_team.team_source() == path):
        try:
            return scene_team.scene_roster(options.flight.drone)
        except QnavError as err:
            raise AddonError(str(err)) from None
    return path or None


def team_job(settings, options: MissionOptions, team: str | Roster) -> FlightJob:
    """A team's job: on the scene's map as edited once it is drawn from this map file (else
    the file), the note saying how the map and the team's pairs differ from their files."""
    path = bpy_path(settings.map_path)
    source: str | Map = path
    changes = []
    if edits_scene(settings):
        try:
            source = scene_map.scene_map(settings)
            changed = scene_map.differences(source, path)
            team_changed = scene_team.differences(options.flight.drone)
        except QnavError as err:
            raise AddonError(str(err)) from None
        if changed:
            changes.append(f"{changed} unlike {Path(path).name}")
        made_from = scene_team.team_source()
        if isinstance(team, Roster) and not made_from:
            changes.append(f"the team of its {len(team.members)} marker pairs")
        elif isinstance(team, Roster) and team_changed:
            changes.append(f"{team_changed} unlike {Path(made_from).name}")
    note = f"{SCENE_NOTE}: {'; '.join(changes)} (Save Map keeps the edits)" if changes else ""
    return FlightJob(source, options, note=note, team=team)


def needs_points(settings, start, goal, source: str) -> None:
    """AddonError, with the panel's way out, when the map has no start or goal line to use."""
    missing = [name for name, point in (("start", start), ("goal", goal)) if point is None]
    if settings.use_map_mission and missing:
        raise AddonError(f"{source}: no {' and no '.join(missing)} line: untick \"Map's start "
                         "and goal\" and set them in the panel (or drag the spheres)")


SCENE_NOTE = "planned the scene as edited"
DRAWN = (Status.SUCCESS, Status.COLLISION, Status.TIMEOUT)
"""Missions that flew, so there is a flight to draw (and a collision to jump to)."""


def draw(scene, settings, mission, as_overlay: bool = False) -> dict:
    """Build the mission's scene (main thread) and show its report in the panel; raises
    AddonError (after recording the report) if there is nothing to draw. ``as_overlay`` (a
    re-plan while editing): the tree, path, trajectory and shells go to the viewport overlay
    and the drone's objects are updated in place (``builders.overlay_scene``), so that no
    data-block is made; Keep as Objects makes them objects later. A team's outcome is
    ``draw_team``'s (always objects)."""
    if isinstance(mission, TeamMission):
        overlay.clear()
        return draw_team(scene, settings, mission)
    record_report(settings, mission.report)
    if mission.status not in DRAWN:
        raise AddonError(f"{mission.status}: {mission.report.message}")
    keep = scene_map.is_scene_source(mission.report.map)  # planned on the scene's own map
    first = not keep and names.BOUNDARY not in bpy.data.objects  # no map on screen before
    # The overlay's drawing makes no cameras: nothing to keep them from.
    with nullcontext() if as_overlay else kept_cameras.kept(scene):
        built = builders.build_scene(scene, mission.arrays(), tree=settings.draw_tree,
                                     inflated=settings.draw_inflated, keep_map=keep,
                                     as_overlay=as_overlay)
    if not keep and mission.map is not None:
        scene_map.remember_mission(mission.map.start, mission.map.goal, mission.map.margin,
                                   bpy_path(settings.map_path))
    builders.hide_single_markers(False)  # a team's pairs deleted: the mission's own show again
    layers.apply(settings)
    if first:
        views.frame_map()
    views.fit_timeline(scene)
    built.update(report=mission.report, mission=mission)
    if mission.status != Status.SUCCESS:
        raise AddonError(f"{mission.status}: {mission.report.message}")
    return built


def keep_objects(scene, settings) -> dict:
    """Keep as Objects: the overlay's mission (the last re-plan's) drawn as objects by the
    same builders as Plan & Fly's (the tree and shells as their Show toggles say), so that it
    renders and saves; the overlay then holds no mission. AddonError when it has none."""
    data = overlay.mission()
    if data is None:
        raise AddonError("no mission in the overlay: Re-plan on change draws one there")
    built: dict = {}
    if settings.draw_inflated and len(np.asarray(data["blocks"])):
        built["inflated"] = builders.build_shells(scene, data["blocks"], float(data["margin"]))
    builders.build_mission_objects(scene, data, built, tree=settings.draw_tree)
    overlay.clear_mission()
    layers.apply(settings)
    return built


def record_report(settings, report) -> None:
    """The panel's copy of the last report (scene properties, so undo and saving the .blend
    keep it consistent with the scene); NaN where the report has None."""
    def number(value) -> float:
        return float(value) if value is not None else NOT_REPORTED

    settings.last_status = str(report.status)
    settings.last_message = report.message
    settings.last_path_length = number(report.path_length_m)
    settings.last_flight_time = number(report.flight_time_s)
    settings.last_tracking_rms = number(report.tracking_rms_m)
    settings.last_min_clearance = number(report.min_clearance_m)
    settings.last_collision_time = number(report.first_collision_s)
    settings.last_margin = number(report.margin_m)
    settings.last_map = Path(settings.map_path).name
    settings.last_made_with = reports.made_with(report.parameters)
    settings.last_fingerprint = reports.fingerprint(report.parameters, settings.map_path)
    settings.last_scene_note = next((n for n in report.notes if n.startswith(SCENE_NOTE)), "")
    settings.last_team = ""


def draw_team(scene, settings, outcome: TeamMission) -> dict:
    """A team's scene: the map (kept as the user left it when the team flew on it), every
    drone in its colour and collections, its marker pairs (moved to what flew: the same
    objects when they flew from the scene); its report in the panel. AddonError (after
    recording the report) when nothing flew or the team did not succeed."""
    record_team_report(settings, outcome)
    report = outcome.report
    if not outcome.missions:
        raise AddonError(f"{report.status}: {report.message}")
    keep = scene_map.is_scene_source(report.map)
    first = not keep and names.BOUNDARY not in bpy.data.objects
    drones = [(name, mission.arrays()) for name, mission in outcome.missions.items()]
    with kept_cameras.kept(scene):
        built = builders.build_team_scene(scene, drones, tree=settings.draw_tree,
                                          inflated=settings.draw_inflated, keep_map=keep)
    if not keep and outcome.map is not None:
        start, goal = mission_points(settings, {"start": outcome.map.start,
                                                "goal": outcome.map.goal})
        builders.build_markers(scene, start, goal)  # the map's own: Save Map keeps them
        scene_map.remember_mission(outcome.map.start, outcome.map.goal, outcome.map.margin,
                                   bpy_path(settings.map_path))
    team_file = bpy_path(settings.team_path) if settings.team_path else ""
    source = team_file if report.team == team_file else scene_team.team_source()
    pairs = [(name, m.map.start, m.map.goal,
              m.report.drone if m.report.drone != settings.drone else None)
             for name, m in outcome.missions.items()]
    builders.build_team_markers(scene, pairs, source)
    layers.apply(settings)
    if first:
        views.frame_map()
    views.fit_timeline(scene)
    built.update(report=report, mission=outcome)
    if report.status != Status.SUCCESS:
        raise AddonError(f"{report.status}: {report.message}")
    return built


def record_team_report(settings, outcome: TeamMission) -> None:
    """The panel's copy of a team's report: its verdict, a line per drone (``last_team``), the
    first collision of any drone (Jump to first collision), the first drone's margin; the
    single mission's numbers say "-" (a team has one per drone)."""
    report = outcome.report
    collisions = [m.report.first_collision_s for m in outcome.missions.values()
                  if m.report.first_collision_s is not None]
    margins = [m.report.margin_m for m in outcome.missions.values() if m.report.margin_m]
    settings.last_status = str(report.status)
    settings.last_message = report.message
    for prop in ("last_path_length", "last_flight_time", "last_tracking_rms",
                 "last_min_clearance"):
        setattr(settings, prop, NOT_REPORTED)
    settings.last_collision_time = min(collisions) if collisions else NOT_REPORTED
    settings.last_margin = margins[0] if margins else NOT_REPORTED
    settings.last_map = Path(settings.map_path).name
    settings.last_made_with = reports.made_with(report.parameters)
    settings.last_fingerprint = reports.fingerprint(report.parameters, settings.map_path,
                                                    settings.team_path)
    settings.last_scene_note = next((n for n in report.notes if n.startswith(SCENE_NOTE)), "")
    settings.last_team = "\n".join(reports.team_lines(report.to_dict()))


def report_is_current(settings) -> bool:
    """Whether the scene's settings and map file are still those of the last report."""
    try:
        current = parameters(mission_options(settings))
    except AddonError:
        return False
    return reports.fingerprint(current, settings.map_path,
                               settings.team_path) == settings.last_fingerprint


def plan_and_fly(scene, settings, progress: Progress | None = None) -> dict:
    """Prepare, fly and draw, synchronously (what Plan & Fly does, without the thread)."""
    kernels.preload()
    return draw(scene, settings, prepare(settings).fly(progress))


def bpy_path(path: str) -> str:
    """Blender's relative paths (//...) made absolute."""
    return bpy.path.abspath(path)
