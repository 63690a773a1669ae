"""The add-on's protocol with the scene: the names of the objects and collections qnav makes
and looks up again, and the custom-property keys its objects carry.

The drawing code makes these objects, and the map editor, re-plan and the operators find them
again by the same names: one spelling here, so a rename cannot break one side only. Plain strings
(no bpy), so anything may import this module.
"""

from __future__ import annotations

from pathlib import Path

TAG = "qnav"
"""The custom property that marks a data-block as qnav's (``clear`` removes only those)."""

COLLECTION = "qnav"
"""The collection holding everything qnav draws, one sub-collection per part."""
PARTS = ("map", "inflated", "tree", "path", "trajectory", "drone", "cameras", "markers")
"""Sub-collections of ``qnav``: renders show a figure by hiding the others."""


def part_collection(part: str) -> str:
    """The name of a part's sub-collection (``qnav map``, ...)."""
    return f"{COLLECTION} {part}"


MAP_PART = part_collection("map")
"""The collection of the editable map: every mesh in it but the boundary and ground is a block."""

BOUNDARY = "qnav boundary"
GROUND = "qnav ground"
DRONE = "qnav drone"
TRAIL = "qnav flown path"
"""The drone's trail (in the drone's collection, shown or hidden on its own)."""
NEW_BLOCK = "qnav block new"
"""Add Block's object (Blender numbers further ones: ``qnav block new.001``)."""
NEW_BLOCK_MESH = "qnav block cube new"
"""The cube mesh that all added blocks share."""
MARKER_POINTS = ("start", "goal")
"""The mission's points that have a draggable sphere."""


def block(index: int) -> str:
    """The object of the map file's block ``index``."""
    return f"qnav block {index}"


def marker(point: str) -> str:
    """The sphere of the mission's ``start`` or ``goal``."""
    return f"qnav {point}"


def camera(view: str) -> str:
    """The camera object of a view (``oblique``, ``top``, ``chase``)."""
    return f"qnav camera {view}"


MARKERS = tuple(marker(point) for point in MARKER_POINTS)
"""The start and goal spheres' object names."""

ROLE = "qnav_role"
"""What a map object is: one of ``ROLE_BLOCK``, ``ROLE_BOUNDARY``, ``ROLE_GROUND``."""
ROLE_BLOCK, ROLE_BOUNDARY, ROLE_GROUND = "block", "boundary", "ground"
BOX = "qnav_box"
"""The box the file gave a block or the boundary (doubles: exact, unlike a transform)."""
INDEX = "qnav_index"
"""A block's index in its file (the order Save Map writes)."""
RGB = "qnav_rgb"
"""A block's colour as the file gave it (0-255)."""
SOURCE = "qnav_source"
"""On the boundary: the map file the scene's map was drawn from."""
MAP_MARGIN = "qnav_map_margin"
"""On the boundary: the file's margin line."""


def remembered_point(point: str) -> str:
    """On the boundary: the key of the file's ``start`` or ``goal`` (doubles)."""
    return f"qnav_{point}"


DRAWN_FOR = "qnav_drawn_for"
"""On the drone: the boundary (6 doubles) and the drawn size it was built for (a re-plan
updates its animation in place only while they hold)."""

REPLAN_UNDO = "qnav re-plan"
"""The undo step a re-plan's drawing is pushed as."""


# --- a team of drones (issue 28): every drone's own objects, collections and marker pair

TEAM_SCENE_SOURCE = "the scene's team"
"""How messages name a team read from the scene's marker pairs."""
DRONE_NAME = "qnav_drone"
"""On a team drone's collections and drawn objects: the drone's name in its team file (found
by this key, not by object names: Blender cuts names past 63 characters)."""
PART = "qnav_part"
"""On a team drone's part collections: which of ``PARTS`` it holds (the Show toggles and the
renders' figures find every drone's part by it)."""
ORDER = "qnav_order"
"""On a team's start marker and drone: its place in the team file (the drones' order)."""
POINT = "qnav_point"
"""On a team's marker: the point its team file gave (doubles, exact: a location is float32)."""
VEHICLE = "qnav_vehicle"
"""On a team's start marker: the drone its team file named, where it is not the panel's."""
TEAM_SOURCE = "qnav_team_source"
"""On the markers' collection: the team file the scene's marker pairs were drawn from ("" when
they were made in the scene)."""
ROLE_TRAIL, ROLE_RING = "trail", "ring"
"""The roles of a team drone's trail (its drone's collection holds it, as the single drone's)
and marker ring (the renders find every drone's ring by it)."""
TEAM_MARKER_POINTS = ("start", "goal")


def team_marker(point: str, name: str) -> str:
    """The marker of drone ``name``'s ``start`` or ``goal``: ``qnav start NAME``. A space, not
    a dot, before the name: Blender names a duplicate of ``qnav start`` ``qnav start.001``,
    which stays a copy of the single mission's sphere, not a drone."""
    return f"qnav {point} {name}"


def team_marker_of(object_name: str) -> tuple[str, str] | None:
    """``(point, name)`` of a team marker's object name, or None for any other object."""
    for point in TEAM_MARKER_POINTS:
        prefix = f"qnav {point} "
        if object_name.startswith(prefix) and len(object_name) > len(prefix):
            return point, object_name[len(prefix):]
    return None


def of_drone(base: str, name: str) -> str:
    """A team drone's own object: ``base`` (the single drone's name for it) and the drone's
    name, ``qnav drone cf1``, ``qnav flown path cf1``."""
    return f"{base} {name}"


def team_collection(name: str, part: str | None = None) -> str:
    """Drone ``name``'s collection (``qnav team cf1``: hide it to hide that drone), or one of
    its parts in it (``qnav team cf1 path``)."""
    return f"{COLLECTION} team {name}" + (f" {part}" if part else "")


def team_file_beside(map_path: str) -> str:
    """The team file Save Map writes beside a map: its stem and ``.team.csv``
    (``room.txt`` -> ``room.team.csv``)."""
    path = Path(map_path)
    return str(path.with_name(f"{path.stem}.team.csv"))
