"""The planner's search tree: one curve of thin blue tubes, a spline per chain of edges."""

from __future__ import annotations

import bpy
import numpy as np

from qnav_core.scene.drawing import TREE_SIMPLIFY, Arrays, drawing_scale, simplify_polyline, tree_chains

from .bpyutil import collection, material, poly_curve

TREE_RGBA = (0.35, 0.55, 0.95, 1.0)


def build_tree(scene: bpy.types.Scene, data: Arrays) -> bpy.types.Object:
    """The search tree as one curve of thin tubes (loose mesh edges would not render): a spline
    per chain of (parent, child) edges, without the chain's collinear nodes (the same line,
    fewer triangles to draw)."""
    nodes = np.asarray(data["tree_nodes"], dtype=float).reshape(-1, 3)
    radius = 0.012 * drawing_scale(data["boundary"])
    runs = [nodes[c] for c in tree_chains(data["tree_parents"])]
    runs = [run[simplify_polyline(run, TREE_SIMPLIFY * radius)] for run in runs]
    obj = poly_curve("qnav tree", collection(scene, "tree"), runs, radius,
                     [material("tree", TREE_RGBA)])
    obj.data.bevel_resolution = 0
    obj.color = TREE_RGBA
    return obj
