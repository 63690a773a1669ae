"""The mission's start (red) and goal (green) as spheres the user may drag; read back before
planning."""

from __future__ import annotations

import bpy

from .. import names
from .bpyutil import collection, link, material, sphere_mesh

MARKERS = dict(zip(names.MARKER_POINTS, ((0.9, 0.1, 0.1, 1.0), (0.1, 0.8, 0.1, 1.0))))
"""Start in red, goal in green: spheres the user may drag, read back before planning."""


def build_markers(scene: bpy.types.Scene, start, goal,
                  radius: float = 0.15) -> dict[str, bpy.types.Object]:
    """The start and goal (either may be None: not drawn) as draggable spheres of ``radius``
    (m), "qnav start" and "qnav goal"."""
    part = collection(scene, "markers")
    out = {}
    for name, point in (("start", start), ("goal", goal)):
        if point is None:
            continue
        mesh = sphere_mesh(f"qnav {name} marker", radius)
        mesh.materials.append(material(name, MARKERS[name]))
        obj = link(bpy.data.objects.new(names.marker(name), mesh), part)
        obj.location = tuple(float(v) for v in point)
        obj.color = MARKERS[name]
        out[name] = obj
    return out


def marker_positions() -> dict[str, tuple[float, float, float]]:
    """Where the user left the start and goal spheres (only those that exist)."""
    return {name: tuple(obj.location) for name in MARKERS
            if (obj := bpy.data.objects.get(names.marker(name))) is not None}
