"""The whole mission scene: every part the mission's arrays have, in one call; or, while the
user edits (``as_overlay``), the tree, path, trajectory and shells as the viewport overlay
(``overlay``) and the drone's existing objects flying the new flight."""

from __future__ import annotations

import bpy
import numpy as np

from qnav_core.scene.drawing import FPS, Arrays

from .. import names, overlay
from .bpyutil import clear
from .cameras import build_cameras, fit_cameras
from .drone import build_drone, update_drone
from .map import build_map, build_shells
from .markers import build_markers
from .path import build_path, build_trajectory
from .tree import build_tree

OVERLAY_KEEPS = ("map", "markers", "drone", "cameras")
"""The parts whose objects an overlay drawing keeps (the map and markers only when planned on
the scene's map): the tree, path, trajectory and shells go to the overlay."""


def build_scene(scene: bpy.types.Scene, data: Arrays, *, tree: bool = True, inflated: bool = True,
                drone: bool = True, fps: int = FPS, speed: float = 1.0,
                keep_map: bool = False, as_overlay: bool = False) -> dict[str, int]:
    """Replace qnav's scene content with the mission in ``data``; returns what it built (counts
    of blocks, shells, tree edges and waypoint spheres). ``keep_map``: the map's objects and the
    markers stay as the user left them (the mission was planned on them); only what follows
    from them is drawn again. ``as_overlay``: see ``overlay_scene``."""
    if as_overlay:
        return overlay_scene(scene, data, drone=drone, fps=fps, speed=speed, keep_map=keep_map)
    overlay.clear_mission()  # objects replace the overlay's mission
    if keep_map:
        clear(scene, keep=("map", "markers"))
        blocks = data["blocks"]
        built = {"blocks": len(blocks),
                 "inflated": build_shells(scene, blocks, float(data["margin"])) if inflated else 0}
    else:
        clear(scene)
        built = build_map(scene, data, inflated=inflated)
    build_mission_objects(scene, data, built, tree=tree)
    if drone and "pos" in data:
        build_drone(scene, data, fps=fps, speed=speed)
    build_cameras(scene, data)
    _markers_and_shading(scene, data, keep_map)
    return built


def build_mission_objects(scene: bpy.types.Scene, data: Arrays, built: dict[str, int], *,
                          tree: bool = True) -> None:
    """The tree (``tree``), the path with its spheres and the trajectory as objects, their
    counts into ``built``."""
    if tree and "tree_nodes" in data:
        build_tree(scene, data)
        built["tree_edges"] = int((np.asarray(data["tree_parents"]) >= 0).sum())
    waypoints = data.get("waypoints")
    if waypoints is not None and len(waypoints) >= 2:
        built.update(build_path(scene, data))
    if "pos_des" in data:
        build_trajectory(scene, data)


def overlay_scene(scene: bpy.types.Scene, data: Arrays, *, drone: bool = True, fps: int = FPS,
                  speed: float = 1.0, keep_map: bool = False) -> dict[str, int]:
    """The mission while the user edits: the tree, path, trajectory and shells as the
    viewport overlay (their objects of an earlier drawing removed), the drone's objects
    flying the new flight in place, the cameras re-fitted, not made again. With ``keep_map``
    (planned on the scene's map) no data-block is made at all; without it the map is drawn
    anew (without shells: the overlay has them)."""
    clear(scene, keep=OVERLAY_KEEPS if keep_map else ("drone", "cameras"))
    if keep_map:
        built = {"blocks": len(np.asarray(data["blocks"]).reshape(-1, 6)), "inflated": 0}
    else:
        built = build_map(scene, data, inflated=False)
    built.update(overlay.show_mission(data))
    if drone and "pos" in data:
        update_drone(scene, data, fps=fps, speed=speed)
    if all(names.camera(view) in bpy.data.objects for view in ("oblique", "top")):
        fit_cameras(scene, data["boundary"], unless_fitted=True)
    else:
        build_cameras(scene, data)
    _markers_and_shading(scene, data, keep_map)
    return built


def _markers_and_shading(scene: bpy.types.Scene, data: Arrays, keep_map: bool) -> None:
    if data.get("start") is not None and not (keep_map and names.marker("start") in bpy.data.objects):
        build_markers(scene, data.get("start"), data.get("goal"))  # kept if the user has them
    if hasattr(scene.display, "shading"):
        scene.display.shading.color_type = "MATERIAL"
