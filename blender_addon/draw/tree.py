"""The planner's search tree: one curve of thin pale tubes, a spline per chain of edges. Dimmed
(thinner than a pixel in a whole-map view, blue-grey) so that it does not cover the path; the
add-on does not build it unless its Show toggle is on."""

from __future__ import annotations

import bpy
import numpy as np

from qnav_core.scene.drawing import TREE_SIMPLIFY, Arrays, simplify_polyline, tree_chains
from qnav_core.scene.legibility import TREE_RADIUS, TREE_RGBA, diagonal

from ..names import of_drone
from .bpyutil import collection, material, poly_curve
from .look import DroneLook

__all__ = ["TREE_RGBA", "build_tree"]


def build_tree(scene: bpy.types.Scene, data: Arrays,
               look: DroneLook | None = None) -> bpy.types.Object:
    """The search tree as one curve of thin tubes (loose mesh edges would not render): a spline
    per chain of (parent, child) edges, without the chain's collinear nodes (the same line,
    fewer triangles to draw). A team drone's (``look``) in a pale shade of its colour."""
    nodes = np.asarray(data["tree_nodes"], dtype=float).reshape(-1, 3)
    radius = TREE_RADIUS * diagonal(data["boundary"])
    runs = [nodes[c] for c in tree_chains(data["tree_parents"])]
    runs = [run[simplify_polyline(run, TREE_SIMPLIFY * radius)] for run in runs]
    if look is None:
        name, part, rgba, label = "qnav tree", collection(scene, "tree"), TREE_RGBA, "tree"
    else:
        name, part, rgba = of_drone("qnav tree", look.name), look.part("tree"), look.pale
        label = of_drone("tree", look.name)
    obj = poly_curve(name, part, runs, radius, [material(label, rgba)])
    obj.data.bevel_resolution = 0
    obj.color = rgba
    return obj
