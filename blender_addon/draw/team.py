"""A team of drones drawn together: the map once, then every drone in its own colour (the team
palette, ``qnav_core.team.colours``) and its own collections (``qnav team NAME`` holding its
``tree``, ``path``, ``trajectory`` and ``drone`` parts: hide it and that drone is gone from the
view), and its start and goal as a draggable pair of markers, ``qnav start NAME`` (a sphere)
and ``qnav goal NAME`` (a cube), in the shared ``qnav markers`` collection."""

from __future__ import annotations

import math

import bpy
import numpy as np

from qnav_core.scene.drawing import FPS, Arrays

from .. import names
from .bpyutil import box_mesh, clear, collection, link, material, sphere_mesh
from .cameras import build_cameras
from .drone import MARKER, build_drone
from .look import DroneLook
from .map import build_map, build_shells
from .path import build_path, build_trajectory
from .tree import build_tree

MARKER_RADIUS = 0.15
"""The start sphere's radius (m), as the single mission's; the goal cube is as wide."""
Pair = tuple[str, np.ndarray, np.ndarray, str | None]
"""A drone's marker pair as a team file gives it: name, start, goal, its drone (or None)."""


def build_team_scene(scene: bpy.types.Scene, drones: list[tuple[str, Arrays]], *,
                     tree: bool = True, inflated: bool = True, fps: int = FPS,
                     speed: float = 1.0, keep_map: bool = False) -> dict[str, int]:
    """Replace qnav's scene content with a team's missions (``(name, arrays)`` in the team
    file's order, every flight from t = 0 on one clock): the map and shells of the first
    drone's arrays (its judged margin), then each drone's tree, path, trajectory and drone in
    its colour; the scene's frames span the longest flight. ``keep_map`` as ``build_scene``."""
    first = drones[0][1]
    if keep_map:
        clear(scene, keep=("map", "markers"))
        built = {"blocks": len(first["blocks"]),
                 "inflated": build_shells(scene, first["blocks"], float(first["margin"]))
                 if inflated else 0}
    else:
        clear(scene)
        built = build_map(scene, first, inflated=inflated)
    built["waypoints"] = 0
    last = 1
    for k, (name, data) in enumerate(drones):
        look = DroneLook(scene, name, k)
        if tree and "tree_nodes" in data:
            build_tree(scene, data, look)
        waypoints = data.get("waypoints")
        if waypoints is not None and len(waypoints) >= 2:
            built["waypoints"] += build_path(scene, data, look)["waypoints"]
        if "pos_des" in data:
            build_trajectory(scene, data, look)
        if "pos" in data:
            build_drone(scene, data, fps=fps, speed=speed, look=look)
            last = max(last, scene.frame_end)
    scene.frame_start, scene.frame_end = 1, last
    build_cameras(scene, first)
    if hasattr(scene.display, "shading"):
        scene.display.shading.color_type = "MATERIAL"
    built["drones"] = len(drones)
    return built


def team_markers() -> dict[str, dict[str, bpy.types.Object]]:
    """The scene's team markers by drone name: ``{"cf1": {"start": obj, "goal": obj}}`` (a
    name may lack one of them: the user deleted it or duplicated one)."""
    found: dict[str, dict[str, bpy.types.Object]] = {}
    for obj in bpy.data.objects:
        parsed = names.team_marker_of(obj.name)
        if parsed is not None and obj.type == "MESH":
            found.setdefault(parsed[1], {})[parsed[0]] = obj
    return found


def ordered_names(markers: dict[str, dict[str, bpy.types.Object]]) -> list[str]:
    """The drones of the scene's marker pairs in their team file's order (its line order,
    remembered on each start marker), those made in the scene after them by name."""
    def key(name: str) -> tuple[float, str]:
        obj = markers[name].get("start") or markers[name].get("goal")
        return float(obj.get(names.ORDER, math.inf)), name

    return sorted(markers, key=key)


def build_team_markers(scene: bpy.types.Scene, pairs: list[Pair], source: str) -> list[str]:
    """The team's marker pairs as ``pairs`` say (the team file's order), in each drone's
    colour: existing markers of those names are moved (the same objects, so a selection and a
    drag survive a re-plan), missing ones made, other team markers removed; each remembers its
    exact point and order, the start its drone; the markers' collection remembers ``source``,
    the team file they came from ("" for pairs made in the scene). Returns the drones left
    without markers: a name so long that Blender would cut the marker's name (past 63 bytes
    before Blender 5)."""
    part = collection(scene, "markers")
    markers = team_markers()
    wanted = {name for name, *_ in pairs}
    stale = [obj for name, objs in markers.items() if name not in wanted for obj in objs.values()]
    if stale:
        bpy.data.batch_remove(stale)
    too_long = [name for k, (name, start, goal, vehicle) in enumerate(pairs)
                if not place_pair(scene, name, start, goal, k, vehicle, markers.get(name, {}))]
    part[names.TEAM_SOURCE] = source
    hide_single_markers(bool(pairs))
    return too_long


def place_pair(scene: bpy.types.Scene, name: str, start, goal, index: int,
               vehicle: str | None = None, existing: dict | None = None) -> bool:
    """Drone ``name``'s marker pair at ``start`` and ``goal`` (``existing`` objects moved, or
    new ones made) in the colour of place ``index``; False (and nothing left) when Blender
    would cut the markers' names."""
    part = collection(scene, "markers")
    look = DroneLook(scene, name, index)
    made = []
    for point, where in (("start", start), ("goal", goal)):
        obj = (existing or {}).get(point) or _new_marker(part, look, point)
        made.append(obj)
        obj.location = tuple(float(v) for v in where)
        obj[names.POINT] = [float(v) for v in where]
        obj[names.ORDER] = index
        _colour(obj, look)
    if any(names.team_marker_of(obj.name) != (point, name)
           for obj, point in zip(made, names.TEAM_MARKER_POINTS)):
        bpy.data.batch_remove(made)
        return False
    if vehicle:
        made[0][names.VEHICLE] = vehicle
    elif names.VEHICLE in made[0]:
        del made[0][names.VEHICLE]
    return True


def _new_marker(part: bpy.types.Collection, look: DroneLook, point: str) -> bpy.types.Object:
    if point == "start":
        mesh = sphere_mesh(names.team_marker("start", look.name), MARKER_RADIUS)
    else:
        mesh = box_mesh(names.team_marker("goal", look.name))
    obj = link(bpy.data.objects.new(names.team_marker(point, look.name), mesh), part)
    if point == "goal":
        obj.scale = (1.6 * MARKER_RADIUS,) * 3
    return obj


def _colour(obj: bpy.types.Object, look: DroneLook) -> None:
    """A marker in its drone's colour (the pair's place in the team may have changed)."""
    mat = material(names.of_drone("marker", look.name) + f" {look.index}", look.rgba)
    if list(obj.data.materials) != [mat]:
        obj.data.materials.clear()
        obj.data.materials.append(mat)
    obj.color = look.rgba


def hide_single_markers(hidden: bool) -> None:
    """The single mission's red and green spheres hidden in a team's scene (Save Map still
    writes them as the map's start and goal: the team's pairs are what flies)."""
    for name in names.MARKERS:
        obj = bpy.data.objects.get(name)
        if obj is not None and obj.hide_viewport != hidden:
            obj.hide_viewport = hidden


def drone_roots() -> list[bpy.types.Object]:
    """The drawn drones' animated roots: the single mission's, or each team drone's in its
    team file's order."""
    single = bpy.data.objects.get(names.DRONE)
    if single is not None:
        return [single]
    roots = [obj for obj in bpy.data.objects
             if obj.get(names.DRONE_NAME) is not None and obj.type == "EMPTY"]
    return sorted(roots, key=lambda obj: obj.get(names.ORDER, 0))


def drone_rings() -> list[bpy.types.Object]:
    """The drawn drones' marker rings, in ``drone_roots``' order."""
    single = bpy.data.objects.get(MARKER)
    if single is not None:
        return [single]
    rings = [obj for obj in bpy.data.objects
             if obj.get(names.DRONE_NAME) is not None and obj.get(names.ROLE) == names.ROLE_RING]
    return sorted(rings, key=lambda obj: obj.get(names.ORDER, 0))
