"""Scene builders: a mission's arrays (``mission.npz``) as Blender objects, all inside one
``qnav`` collection with one sub-collection per part, one module per part drawn (``map``,
``tree``, ``path``, ``drone``, ``cameras``, ``markers``; ``build`` draws them all, ``team`` a
team's, each drone in its own colour and collections, ``look`` says how). The
numbers they draw (sizes, chains, speed bins, frames, camera paths) come from
``qnav_core.scene.drawing``; the bpy helpers they share live in ``bpyutil``.

Frames: Blender's world is qnav's (z up, metres).
"""

from __future__ import annotations

from qnav_core.scene.drawing import FPS

from .bpyutil import COLLECTION, PARTS, TAG, clear, collection, keyframes, part_collections, tag
from .build import build_mission_objects, build_scene, overlay_scene
from .cameras import build_cameras, build_chase_camera, build_follow_camera, fit_cameras
from .drone import build_drone, trail_action, update_drone
from .map import build_map, build_shells
from .markers import MARKERS, build_markers, marker_positions
from .path import build_path, build_trajectory
from .team import (
    build_team_markers,
    build_team_scene,
    drone_rings,
    drone_roots,
    hide_single_markers,
    ordered_names,
    place_pair,
    team_markers,
)
from .tree import build_tree

__all__ = [
    "COLLECTION", "FPS", "MARKERS", "PARTS", "TAG", "build_cameras", "build_chase_camera",
    "build_follow_camera",
    "build_drone", "build_map", "build_markers", "build_path", "build_scene", "build_shells",
    "build_trajectory", "build_tree", "clear", "collection", "fit_cameras", "keyframes",
    "marker_positions", "tag", "trail_action", "part_collections", "build_team_markers",
    "build_team_scene", "drone_rings", "drone_roots", "hide_single_markers", "ordered_names",
    "team_markers", "place_pair", "build_mission_objects", "overlay_scene", "update_drone",
]
