"""The plan: the shortcut path (red) with spheres at its corners (green), and the desired
trajectory coloured by speed (blue slow, red fast); thicknesses are fractions of the map's
diagonal (``qnav_core.scene.legibility``), so that they read in a whole-map view."""

from __future__ import annotations

import bpy
import numpy as np

from qnav_core.scene import legibility
from qnav_core.scene.drawing import (
    SPEED_BINS,
    TRAJECTORY_SIMPLIFY,
    Arrays,
    simplify_polyline,
    speed_runs,
    waypoint_corners,
)
from qnav_core.scene.legibility import (
    PATH_RADIUS,
    PATH_RGBA,
    TRAJECTORY_RADIUS,
    WAYPOINT_RADIUS,
    WAYPOINT_RGBA,
    diagonal,
)

from .bpyutil import collection, link, material, poly_curve, sphere_mesh

__all__ = ["PATH_RGBA", "WAYPOINT_RGBA", "build_path", "build_trajectory", "speed_rgba"]


def speed_rgba(k: int) -> tuple[float, float, float, float]:
    """Speed bin k's colour: blue (0, slowest) to red (``SPEED_BINS - 1``, fastest); the one
    colour scale of ``legibility``, which the video's legend shows too."""
    return legibility.speed_rgba(k, SPEED_BINS)


def build_path(scene: bpy.types.Scene, data: Arrays) -> dict[str, int]:
    """The planned (shortcut) path in red, its corners as green spheres; returns the number of
    spheres."""
    part = collection(scene, "path")
    waypoints = np.asarray(data["waypoints"], dtype=float).reshape(-1, 3)
    size = diagonal(data["boundary"])
    path = poly_curve("qnav path", part, [waypoints], PATH_RADIUS * size,
                      [material("path", PATH_RGBA)])
    path.color = PATH_RGBA  # Workbench's object colour mode too
    sphere = sphere_mesh("qnav waypoint", WAYPOINT_RADIUS * size)
    corners = waypoint_corners(waypoints)
    sphere.materials.append(material("waypoint", WAYPOINT_RGBA))
    for i, p in enumerate(corners):
        obj = bpy.data.objects.new(f"qnav waypoint {i}", sphere)
        obj.location = p
        obj.color = WAYPOINT_RGBA
        link(obj, part)
    return {"waypoints": len(corners)}


def build_trajectory(scene: bpy.types.Scene, data: Arrays) -> bpy.types.Object:
    """The desired trajectory as a smooth curve coloured by speed (a spline per speed bin run,
    each with its bin's material), without the samples that lie on a straighter line to within
    ``TRAJECTORY_SIMPLIFY`` of the tube's radius."""
    runs, bins = speed_runs(np.asarray(data["pos_des"], dtype=float),
                            np.asarray(data["vel_des"], dtype=float))
    radius = TRAJECTORY_RADIUS * diagonal(data["boundary"])
    runs = [run[simplify_polyline(run, TRAJECTORY_SIMPLIFY * radius)] for run in runs]
    materials = [material(f"speed {k}", speed_rgba(k)) for k in range(SPEED_BINS)]
    return poly_curve("qnav trajectory", collection(scene, "trajectory"), runs, radius, materials,
                      bins)
