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

from ..names import of_drone
from .bpyutil import collection, link, material, poly_curve, sphere_mesh
from .look import DroneLook

__all__ = ["PATH_RGBA", "WAYPOINT_RGBA", "build_path", "build_trajectory", "speed_rgba"]


def speed_rgba(k: int) -> tuple[float, float, float, float]:
    """Speed bin k's colour: blue (0, slowest) to red (``SPEED_BINS - 1``, fastest); the one
    colour scale of ``legibility``, which the video's legend shows too."""
    return legibility.speed_rgba(k, SPEED_BINS)


def build_path(scene: bpy.types.Scene, data: Arrays,
               look: DroneLook | None = None) -> dict[str, int]:
    """The planned (shortcut) path in red, its corners as green spheres (a team drone's
    ``look``: both in its colour, in its own collection); returns the number of spheres."""
    part = collection(scene, "path") if look is None else look.part("path")
    path_rgba = PATH_RGBA if look is None else look.rgba
    waypoint_rgba = WAYPOINT_RGBA if look is None else look.rgba
    waypoints = np.asarray(data["waypoints"], dtype=float).reshape(-1, 3)
    size = diagonal(data["boundary"])
    path = poly_curve(_named("qnav path", look), part, [waypoints], PATH_RADIUS * size,
                      [material(_named("path", look), path_rgba)])
    path.color = path_rgba  # Workbench's object colour mode too
    sphere = sphere_mesh(_named("qnav waypoint", look), WAYPOINT_RADIUS * size)
    corners = waypoint_corners(waypoints)
    sphere.materials.append(material(_named("waypoint", look), waypoint_rgba))
    for i, p in enumerate(corners):
        obj = bpy.data.objects.new(_named(f"qnav waypoint {i}", look), sphere)
        obj.location = p
        obj.color = waypoint_rgba
        link(obj, part)
    return {"waypoints": len(corners)}


def build_trajectory(scene: bpy.types.Scene, data: Arrays,
                     look: DroneLook | None = None) -> bpy.types.Object:
    """The desired trajectory as a smooth curve coloured by speed (a spline per speed bin run,
    each with its bin's material), without the samples that lie on a straighter line to within
    ``TRAJECTORY_SIMPLIFY`` of the tube's radius. A team drone's (``look``) is one curve in a
    lighter shade of its colour: the speed colours would hide whose it is."""
    pos_des = np.asarray(data["pos_des"], dtype=float)
    radius = TRAJECTORY_RADIUS * diagonal(data["boundary"])
    if look is not None:
        curve = poly_curve(_named("qnav trajectory", look), look.part("trajectory"),
                           [pos_des[simplify_polyline(pos_des, TRAJECTORY_SIMPLIFY * radius)]],
                           radius, [material(_named("trajectory", look), look.light)])
        curve.color = look.light
        return curve
    runs, bins = speed_runs(pos_des, np.asarray(data["vel_des"], dtype=float))
    runs = [run[simplify_polyline(run, TRAJECTORY_SIMPLIFY * radius)] for run in runs]
    materials = [material(f"speed {k}", speed_rgba(k)) for k in range(SPEED_BINS)]
    return poly_curve("qnav trajectory", collection(scene, "trajectory"), runs, radius, materials,
                      bins)


def _named(base: str, look: DroneLook | None) -> str:
    """The single mission's name for a thing, or a team drone's own (``qnav path cf1``)."""
    return base if look is None else of_drone(base, look.name)
