"""Views that show qnav's work: the 3D views framed on the map (not on the startup camera,
light and cube, nor on qnav's far-away cameras, which Home frames too), the timeline fitted
to the flight, and the flight played from its start.

Framing sets each 3D view's ``region_3d`` directly (no operator needing a real window), so it
works in the ``bpy`` module too; fitting the timeline's view and playing need a window (skipped
without one)."""

from __future__ import annotations

import math

import bpy
from mathutils import Vector

from . import names
from .draw.team import drone_roots

FIT_MARGIN = 1.15
"""Room around the map's bounding sphere in a framed view."""
VIEWPORT_HALF_PLANE_MM = 36.0
"""Half the 3D view's image plane for its ``lens`` (Blender's viewport frames twice a 36 mm
sensor: a 50 mm view lens sees about 72 degrees across)."""


def map_bounds() -> tuple[Vector, float] | None:
    """The centre and the half-diagonal of the map's objects (its boundary and blocks; not the
    renders' ground, a slab under the floor), or None when no map is drawn."""
    part = bpy.data.collections.get(names.MAP_PART)
    if part is None:
        return None
    bpy.context.view_layer.update()  # objects just built have no world matrix before
    corners = [obj.matrix_world @ Vector(c) for obj in part.objects if obj.name != names.GROUND
               for c in obj.bound_box]
    if not corners:
        return None
    lo = Vector([min(c[i] for c in corners) for i in range(3)])
    hi = Vector([max(c[i] for c in corners) for i in range(3)])
    return (lo + hi) / 2.0, (hi - lo).length / 2.0


def view_areas(kind: str) -> list[tuple[bpy.types.Window | None, bpy.types.Area]]:
    """The areas of ``kind`` on every window's screen (every screen's without a window)."""
    windows = list(getattr(bpy.context.window_manager, "windows", ()))
    if windows:
        return [(w, a) for w in windows if w.screen for a in w.screen.areas if a.type == kind]
    return [(None, a) for s in bpy.data.screens for a in s.areas if a.type == kind]


def fitting_distance(radius: float, lens: float, width: int, height: int) -> float:
    """How far from its centre a view must be to show a sphere of ``radius`` whole, for the
    view's lens and its region's size in pixels (the narrower side limits)."""
    narrow = min(width, height) / max(width, height, 1) if width > 0 and height > 0 else 1.0
    half_angle = math.atan(VIEWPORT_HALF_PLANE_MM / max(lens, 1.0) * narrow)
    return FIT_MARGIN * radius / math.sin(half_angle)


def frame_map() -> int:
    """Point every 3D view at the map's centre, far enough to see it whole; returns how many
    views were framed (0: no map, or no 3D view)."""
    bounds = map_bounds()
    if bounds is None:
        return 0
    centre, radius = bounds
    framed = 0
    for _, area in view_areas("VIEW_3D"):
        space = area.spaces.active
        view = getattr(space, "region_3d", None)
        if view is None:
            continue
        width, height = _free_size(area)
        view.view_location = centre
        view.view_distance = max(fitting_distance(radius, space.lens, width, height), radius)
        space.clip_end = max(space.clip_end, 4.0 * view.view_distance)
        framed += 1
        area.tag_redraw()
    return framed


def _free_size(area: bpy.types.Area) -> tuple[int, int]:
    """The 3D view's drawing size, less the sidebar that overlaps it."""
    width, height = area.width, area.height
    for region in area.regions:
        if region.type == "UI" and region.width > 1:
            width -= region.width
    return max(width, 1), max(height, 1)


def flight_range() -> tuple[int, int] | None:
    """The first and last frames of the drawn flight (the drone's animation; a team's: from
    the first drone's first to the last one's last), or None."""
    ranges = []
    for drone in drone_roots():
        anim = drone.animation_data
        if anim is not None and anim.action is not None:
            first, last = anim.action.frame_range
            ranges.append((int(round(first)), int(round(last))))
    if not ranges:
        return None
    return min(r[0] for r in ranges), max(r[1] for r in ranges)


_TIMELINE_FITTED: dict[int, tuple[int, int]] = {}
"""The frame range each scene's timelines were last fitted to (``fit_timeline``)."""


def fit_timeline(scene: bpy.types.Scene) -> tuple[int, int] | None:
    """The scene's frame range set to the flight's and, in a window, every timeline's view fitted
    to it where the range changed (a kept re-plan flies the same flight: the view the user may
    have scrolled stays, and no operator runs, each of which first evaluates the scene: 36 ms
    on the city); returns the range (None: no flight drawn)."""
    frames = flight_range()
    if frames is None:
        return None
    scene.frame_start, scene.frame_end = frames
    if bpy.app.background or _TIMELINE_FITTED.get(scene.as_pointer()) == frames:
        return frames
    _TIMELINE_FITTED[scene.as_pointer()] = frames
    for window, area in view_areas("DOPESHEET_EDITOR"):
        region = next((r for r in area.regions if r.type == "WINDOW"), None)
        if window is None or region is None:
            continue
        try:
            with bpy.context.temp_override(window=window, area=area, region=region):
                bpy.ops.action.view_all()
        except RuntimeError:  # an editor mode without the operator: its view stays
            continue
    return frames


def play_flight(scene: bpy.types.Scene) -> bool:
    """Put the timeline on the flight's first frame and, in a window, play it (from there even
    if it was playing). Whether it plays (False headless, or with no flight)."""
    frames = flight_range()
    if frames is None:
        return False
    scene.frame_set(frames[0])
    screen = bpy.context.screen
    if bpy.app.background or screen is None:
        return False
    if screen.is_animation_playing:
        bpy.ops.screen.animation_cancel(restore_frame=False)
        scene.frame_set(frames[0])
    bpy.ops.screen.animation_play()
    return True


TOLD = "qnav_told_foreign"
"""Scene property: the names of objects the user was already told are not part of the map."""


def foreign_meshes_in_map() -> list[str]:
    """Mesh objects that are not qnav's (the factory startup's cube, the user's own) but stand
    inside the drawn map's bounds, where they look like blocks; qnav leaves them alone."""
    bounds = map_bounds()
    if bounds is None:
        return []
    centre, radius = bounds
    foreign = []
    for obj in bpy.context.scene.objects:
        if obj.type != "MESH" or any(c.name == names.COLLECTION or c.name.startswith(
                names.COLLECTION + " ") for c in obj.users_collection):
            continue
        corners = [obj.matrix_world @ Vector(c) for c in obj.bound_box]
        lo = [min(c[i] for c in corners) for i in range(3)]
        hi = [max(c[i] for c in corners) for i in range(3)]
        nearest = Vector([min(max(centre[i], lo[i]), hi[i]) for i in range(3)])  # to the centre
        if (nearest - centre).length < radius:
            foreign.append(obj.name)
    return sorted(foreign)


def foreign_note(scene) -> str:
    """Once per object and scene: which objects inside the map are not its blocks ("" if none
    or the user was told already)."""
    told = set(str(scene.get(TOLD, "")).split("\n")) - {""}
    new = [name for name in foreign_meshes_in_map() if name not in told]
    if not new:
        return ""
    scene[TOLD] = "\n".join(sorted(told | set(new)))
    listed = ", ".join(f"'{name}'" for name in new)
    return (f"{listed} {'is' if len(new) == 1 else 'are'} not part of the map (its blocks are in"
            f" the qnav collection): hide or delete {'it' if len(new) == 1 else 'them'} if"
            f" {'it gets' if len(new) == 1 else 'they get'} in the way")
