"""The whole mission scene: every part the mission's arrays have, in one call."""

from __future__ import annotations

import bpy
import numpy as np

from qnav_core.scene.drawing import FPS, Arrays

from .. import names
from .bpyutil import clear
from .cameras import build_cameras
from .drone import build_drone
from .map import build_map, build_shells
from .markers import build_markers
from .path import build_path, build_trajectory
from .tree import build_tree


def build_scene(scene: bpy.types.Scene, data: Arrays, *, tree: bool = True, inflated: bool = True,
                drone: bool = True, fps: int = FPS, speed: float = 1.0,
                keep_map: bool = False) -> dict[str, int]:
    """Replace qnav's scene content with the mission in ``data``; returns what it built (counts
    of blocks, shells, tree edges and waypoint spheres). ``keep_map``: the map's objects and the
    markers stay as the user left them (the mission was planned on them); only what follows
    from them is drawn again."""
    if keep_map:
        clear(scene, keep=("map", "markers"))
        blocks = data["blocks"]
        built = {"blocks": len(blocks),
                 "inflated": build_shells(scene, blocks, float(data["margin"])) if inflated else 0}
    else:
        clear(scene)
        built = build_map(scene, data, inflated=inflated)
    if tree and "tree_nodes" in data:
        build_tree(scene, data)
        built["tree_edges"] = int((np.asarray(data["tree_parents"]) >= 0).sum())
    waypoints = data.get("waypoints")
    if waypoints is not None and len(waypoints) >= 2:
        built.update(build_path(scene, data))
    if "pos_des" in data:
        build_trajectory(scene, data)
    if drone and "pos" in data:
        build_drone(scene, data, fps=fps, speed=speed)
    build_cameras(scene, data)
    if data.get("start") is not None and not (keep_map and names.marker("start") in bpy.data.objects):
        build_markers(scene, data.get("start"), data.get("goal"))  # kept if the user has them
    if hasattr(scene.display, "shading"):
        scene.display.shading.color_type = "MATERIAL"
    return built
