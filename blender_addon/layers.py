"""The Show panel's layers: one toggle per thing drawn (tree, shells, path, trajectory, drone,
trail) that hides or shows what is already in the scene, so that a user looks at the path
without planning again; every drawing applies the toggles to what it made.

Hiding is the objects' ``hide_viewport`` (the viewport only: renders have their own
``hide_render``, set by ``render.scene``). The tree and the shells are also not built while
their toggle is off (``draw_tree``, ``draw_inflated``: a city's tree is large). The tree is off
by default: it covered the path and the drone at the default zoom (issue 29's "legible by
default"); a user who wants the planner's search turns it on.
"""

from __future__ import annotations

import bpy

from . import names, redraw
from .draw.bpyutil import part_collections

LAYERS: dict[str, tuple[str, str, str]] = {
    "tree": ("draw_tree", "Tree", "The planner's search tree (not built while off)"),
    "inflated": ("draw_inflated", "Shells",
                 "The blocks grown by the margin: the space the drone's centre must keep out "
                 "of (not built while off)"),
    "path": ("show_path", "Path", "The shortened path and its waypoints"),
    "trajectory": ("show_trajectory", "Trajectory", "The smooth trajectory the drone follows"),
    "drone": ("show_drone", "Drone", "The drone flying the mission"),
    "trail": ("show_trail", "Trail", "The path the drone has flown so far"),
}
"""Layer -> (its toggle's property, label, tooltip), in the Show panel's order."""
OFF_BY_DEFAULT = frozenset({"tree"})
"""The layers not drawn until their toggle is turned on."""


def objects(layer: str) -> list[bpy.types.Object]:
    """The drawn objects of one layer (the trail lives in the drone's collection), every team
    drone's included. A list: hiding an object rebuilds ``all_objects``' cache, so iterating
    it meanwhile crashes."""
    part = "drone" if layer == "trail" else layer
    return [obj for found in part_collections(part) for obj in list(found.all_objects)
            if part != "drone" or _is_trail(obj) == (layer == "trail")]


def _is_trail(obj: bpy.types.Object) -> bool:
    return obj.name == names.TRAIL or obj.get(names.ROLE) == names.ROLE_TRAIL


def apply(settings) -> None:
    """Hide or show every layer's objects as its toggle says."""
    for layer, (prop, _, _) in LAYERS.items():
        shown = getattr(settings, prop)
        for obj in objects(layer):
            if obj.hide_viewport == shown:
                obj.hide_viewport = not shown


def on_toggle(settings, _context) -> None:
    """A toggle's update: the scene's drawing follows at once (the overlay's too: it reads the
    toggles when it draws)."""
    apply(settings)
    redraw.views()


def properties() -> dict:
    """The toggles as scene properties (on by default but ``OFF_BY_DEFAULT``'s)."""
    return {prop: bpy.props.BoolProperty(name=label, default=layer not in OFF_BY_DEFAULT,
                                         description=tip, update=on_toggle)
            for layer, (prop, label, tip) in LAYERS.items()}
