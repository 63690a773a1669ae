"""A team as the scene holds it: its drones' start and goal markers read back into a roster,
compared with the team file they came from, saved beside the map, and a pair added.

The convention (``names.team_marker``): a mesh object named ``qnav start NAME`` and one named
``qnav goal NAME`` are the start and goal of drone NAME (a name as a team file allows: letters,
digits, ``-``, ``_``, ``.``). A scene with one or more such pairs flies them as a team (the
single mission's ``qnav start`` and ``qnav goal`` are then the map's own start and goal, kept
by Save Map but not flown). The drones' order is their team file's (remembered on each start
marker), pairs made in the scene after them by name. Save Map writes the pairs to
``MAPSTEM.team.csv`` beside the map (``names.team_file_beside``).

Precision as for blocks (``scene_map``): each marker remembers its file's exact point, which it
gives back while its location still matches it to float32's rounding.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np

from qnav_core.base.errors import QnavError
from qnav_core.base.outputs import (
    OutputError,
    check_output_file,
    keep_backup,
    write_text_atomic,
)
from qnav_core.team.roster import Roster, TeamRow, parse_roster, read_roster, roster_text

from . import draw as builders
from . import names, scene_map
from .scene_map import SceneMapError, remembered


def team_source() -> str:
    """The team file the scene's marker pairs were drawn from ("" if none, or made here)."""
    part = bpy.data.collections.get(names.part_collection("markers"))
    return str(part.get(names.TEAM_SOURCE, "")) if part is not None else ""


def has_team() -> bool:
    """Whether the scene holds marker pairs of a team (then Plan & Fly flies them)."""
    return bool(builders.team_markers())


def team_rows() -> list[TeamRow]:
    """The scene's pairs as team-file rows, in the team's order; SceneMapError naming a marker
    without its partner."""
    markers = builders.team_markers()
    rows = []
    for name in builders.ordered_names(markers):
        pair = markers[name]
        for point, other in (("start", "goal"), ("goal", "start")):
            if other not in pair:
                raise SceneMapError(f"{pair[point].name}: has no {other} (a team's drone needs"
                                    f" both '{names.team_marker('start', name)}' and"
                                    f" '{names.team_marker('goal', name)}'; add it or delete"
                                    " this one)")
        start, goal = (remembered(pair[p], names.POINT, np.array(pair[p].location, dtype=float))
                       for p in ("start", "goal"))
        rows.append((name, start, goal, pair["start"].get(names.VEHICLE)))
    return rows


def scene_source(source: str) -> str:
    """How messages name the scene's team: "the scene's team (team.csv as edited)"."""
    label = names.TEAM_SCENE_SOURCE
    return f"{label} ({Path(source).name} as edited)" if source else label


def scene_roster(default_drone: str) -> Roster | None:
    """The scene's team as a roster (the text Save Map would write, read as a team file is),
    or None without pairs; SceneMapError or TeamError (one line) if it cannot be one."""
    rows = team_rows()
    if not rows:
        return None
    return parse_roster(roster_text(rows), scene_source(team_source()), default_drone)


def differences(default_drone: str) -> str:
    """How the scene's team differs from its team file ("" when it does not, there is none,
    or the file cannot be read: then nothing is compared), as "the team: cf2 moved, drone3
    added"; pairs made in the scene without a file are "the team's 2 drones (no team file)"."""
    rows = team_rows()
    source = team_source()
    if not rows:
        return ""
    if not source:
        return f"the team's {len(rows)} drone{'s' if len(rows) > 1 else ''} (no team file)"
    try:
        saved = read_roster(source, default_drone)
    except QnavError:
        return ""
    before = {m.name: (m.start, m.goal) for m in saved.members}
    now = [name for name, *_ in rows]
    moved = [name for name, start, goal, _ in rows if name in before and not (
        np.array_equal(start, before[name][0]) and np.array_equal(goal, before[name][1]))]
    found = [f"{', '.join(group)} {what}" for group, what in (
        (moved, "moved"), ([n for n in now if n not in before], "added"),
        ([n for n in before if n not in now], "removed")) if group]
    if not found and now != list(before):
        found.append("the order")
    return f"the team: {', '.join(found)}" if found else ""


@dataclass(frozen=True)
class TeamSave:
    """The team file Save Map is about to write: where, what, and the file it replaces (kept
    as a backup)."""

    path: Path
    text: str
    rows: list[TeamRow]


def plan_save(settings, map_path: str, replace: bool) -> TeamSave | None:
    """Check, before the map is written, that the scene's team can be saved beside it: None
    without pairs; SceneMapError if the file there is not the scene's own team file (the one
    its pairs came from, or the panel's) and ``replace`` was not asked, or cannot be
    written."""
    rows = team_rows()
    if not rows:
        return None
    target = Path(names.team_file_beside(map_path))
    try:
        check_output_file(target, force=True)
    except OutputError as err:
        raise SceneMapError(str(err)) from None
    own = {Path(p).resolve() for p in (team_source(), bpy.path.abspath(settings.team_path)) if p}
    if target.exists() and not replace and target.resolve() not in own:
        raise SceneMapError(f"{target}: a team file that is not this scene's is there: tick"
                            " \"Replace team file\" to replace it (it is kept as a backup), or"
                            " save the map under another name")
    return TeamSave(target, roster_text(rows), rows)


def write_team(settings, save: TeamSave) -> Path | None:
    """Write the planned team file atomically (a file there kept as ``NAME.bak``, never
    overwriting a backup); the scene's pairs then remember it as their file. Returns the
    backup, if any."""
    backup = None
    try:
        if save.path.exists():
            backup = keep_backup(save.path)
        write_text_atomic(save.path, save.text)
    except (OSError, QnavError) as err:
        raise SceneMapError(f"{save.path}: cannot write the team file"
                            f" ({getattr(err, 'strerror', None) or err})") from None
    markers = builders.team_markers()
    for k, (name, start, goal, _) in enumerate(save.rows):
        for point, where in (("start", start), ("goal", goal)):
            markers[name][point][names.POINT] = [float(v) for v in where]
            markers[name][point][names.ORDER] = k
    bpy.data.collections[names.part_collection("markers")][names.TEAM_SOURCE] = str(save.path)
    settings.team_path = str(save.path)
    return backup


def save_map_and_team(settings, path: str,
                      replace_team: bool = False) -> tuple[Path, Path | None, Path | None]:
    """Save Map: the map (``scene_map.save_map``) and, for a scene with a team, its team file
    beside it, checked before anything is written. Returns (map, its backup, team file)."""
    team = plan_save(settings, path, replace_team)
    written, backup = scene_map.save_map(settings, path)
    if team is not None:
        write_team(settings, team)
    return written, backup, team.path if team is not None else None


FIRST_DRONE = "drone1"
"""The name Add Drone gives the single mission's pair when it turns the scene into a team."""


def add_drone(scene: bpy.types.Scene) -> str:
    """One more drone's pair: at the 3D cursor (inside the map, else at its centre) and its
    mirror image through the map's centre (x and y), named ``droneK`` (the first free K). A
    scene without pairs first gets the single mission's start and goal as ``drone1``, so that
    the mission on screen is the team's first drone. Returns the new drone's name."""
    boundary = bpy.data.objects.get(names.BOUNDARY)
    if boundary is None:
        raise SceneMapError("no map in the scene: Load Map first")
    box = np.array(boundary.get(names.BOX), dtype=float)
    markers = builders.team_markers()
    count = len(markers)
    if not markers:
        single = _single_pair(boundary)
        if single is not None:
            builders.place_pair(scene, FIRST_DRONE, *single, 0)
            count = 1
    taken = set(builders.team_markers())
    name = next(f"drone{k}" for k in range(1, len(taken) + 2) if f"drone{k}" not in taken)
    start, goal = _new_points(box, np.array(scene.cursor.location, dtype=float), count)
    if not builders.place_pair(scene, name, start, goal, count):
        raise SceneMapError(f"{name}: cannot name its markers")  # never: the name is short
    builders.hide_single_markers(True)
    return name


def _single_pair(boundary: bpy.types.Object) -> tuple[np.ndarray, np.ndarray] | None:
    """The single mission's start and goal spheres' points (exact where unmoved), if both."""
    points = []
    for point in names.MARKER_POINTS:
        obj = bpy.data.objects.get(names.marker(point))
        if obj is None:
            return None
        points.append(remembered(boundary, names.remembered_point(point),
                                 np.array(obj.location, dtype=float)))
    return points[0], points[1]


CORNERS = ((0.2, 0.2), (0.8, 0.8), (0.2, 0.8), (0.8, 0.2))
"""Where new starts go when the 3D cursor is outside the map (fractions of its x and y, in
turn): the goals are their mirror images, so new drones cross the map."""


def _new_points(box: np.ndarray, cursor: np.ndarray,
                count: int) -> tuple[np.ndarray, np.ndarray]:
    """A new pair's start (the cursor if inside the map, else a corner's region in turn, at
    mid height) and goal (the start mirrored through the map's centre in x and y; a quarter of
    the map along x from a start near the centre)."""
    lo, hi = box[:3], box[3:]
    centre = (lo + hi) / 2
    if np.all(cursor > lo) and np.all(cursor < hi):
        start = cursor
    else:
        fx, fy = CORNERS[count % len(CORNERS)]
        start = np.array([lo[0] + fx * (hi[0] - lo[0]), lo[1] + fy * (hi[1] - lo[1]), centre[2]])
    goal = np.r_[2 * centre[:2] - start[:2], start[2]]
    if np.linalg.norm(goal - start) < 0.25 * float(np.min(hi[:2] - lo[:2])):
        goal = start + np.r_[0.25 * (hi[0] - lo[0]), 0.0, 0.0]
    return start, goal
