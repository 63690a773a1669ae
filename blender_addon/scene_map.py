"""The map as the scene holds it: the blocks, boundary and markers the user may have moved,
scaled, duplicated, added or deleted, read back into a ``qnav_core.world.maps.Map``, compared with its
file and saved.

What counts: every mesh object in the ``qnav map`` collection is a block (cubes drawn by Load Map,
Add Block, Shift+D duplicates, a cube added there with Shift+A), except the boundary and the
ground. A block is its world-space bounding box; one turned by anything but quarter turns is
refused, naming it (a map block is an axis-aligned box: the planner could not fly around what the
file would say). Its colour is its first material's, else its object colour.

Precision: Blender keeps transforms in 32-bit floats, so a block read back from its transform is
the file's number to ~1e-7 relative. Each drawn object remembers the file's own numbers (custom
properties are doubles); a block whose box still matches them to within float32's rounding gives
them back exactly, so Load Map then Save Map writes the numbers the file had.
"""

from __future__ import annotations

import functools
import math
import os
from collections import Counter
from pathlib import Path

import bpy
import numpy as np

from qnav_core.base.errors import QnavError
from qnav_core.base.outputs import (
    OutputError,
    check_output_file,
    keep_backup,
    write_text_atomic,
)
from qnav_core.base.resources import maps_dir
from qnav_core.world.maps import COORDINATE_LIMIT_M, DEFAULT_COLOR, Map, read_map, to_json, to_text

from . import names
from .draw.bpyutil import read_all, world_matrices
from .draw.map import remember
from .options import float32

FLOAT32_MATCH = 4e-7
"""Relative distance (a few float32 steps) within which a box read from Blender is taken to be
the number the object remembers."""
SCENE_SOURCE = "the scene"
"""How messages name the scene's map: "the scene (room.txt as edited)"."""
COLOR_MATCH = 0.13
"""0-255 units: blocks share a material per colour rounded to 1e-3 of full scale (0.1275), so
a material within that of the remembered colour is that colour."""


class SceneMapError(QnavError):
    """The scene's map cannot be read or saved: one line naming the object."""


def has_scene_map() -> bool:
    """Whether the scene holds a drawn map (its boundary box) to read back."""
    return bpy.data.objects.get(names.BOUNDARY) is not None


def _world_box(obj: bpy.types.Object, matrix: np.ndarray | None = None) -> np.ndarray:
    """The object's axis-aligned box in world coordinates (``matrix``: its world matrix, if
    already read); SceneMapError if it is turned."""
    matrix = np.array(obj.matrix_world if matrix is None else matrix, dtype=float)
    linear = matrix[:3, :3]
    scale = np.linalg.norm(linear, axis=0)
    if np.any(scale <= 0):
        raise SceneMapError(f"{obj.name}: has no size along an axis (scale 0)")
    unit = np.abs(linear / scale)
    if not np.allclose(np.sort(unit, axis=0)[-1], 1.0, atol=1e-5) or not np.allclose(
            unit.sum(axis=0), 1.0, atol=1e-5):
        angle = math.degrees(math.acos(min(1.0, float(np.clip(np.trace(unit) - 1, -2, 2)) / 2)))
        raise SceneMapError(f"{obj.name}: rotated by about {angle:.1f} degrees; map blocks are "
                            "axis-aligned boxes (clear its rotation with Alt+R, or apply it)")
    corners = np.array([corner[:] for corner in obj.bound_box])
    world = corners @ linear.T + matrix[:3, 3]
    return np.r_[world.min(axis=0), world.max(axis=0)]


def remembered(obj: bpy.types.Object, key: str, value: np.ndarray) -> np.ndarray:
    """The object's remembered numbers if ``value`` is them to within float32 rounding."""
    stored = obj.get(key)
    if stored is None or len(stored) != len(value):
        return value
    stored = np.array(stored, dtype=float)
    scale = max(1.0, float(np.abs(stored).max()))
    return stored if np.abs(stored - value).max() <= FLOAT32_MATCH * scale else value


_BOXES: dict[tuple, np.ndarray] = {}
"""Boxes already read, by what they follow from (the object's name, transform, mesh and size):
reading a box from its corners is 0.2 ms, and a re-plan after one block moved would read the
city's 1,213 (0.25 s) to find one changed. ``forget_box`` drops an object whose mesh changed
in Edit Mode (its transform and size may stay the same)."""
_BOXES_MAX = 20_000


def _box_key(obj: bpy.types.Object, matrix: np.ndarray, dimensions: np.ndarray) -> tuple:
    return (obj.name, matrix.astype(np.float32).tobytes(),
            obj.data.as_pointer() if obj.data is not None else 0,
            dimensions.astype(np.float32).tobytes(), tuple(obj.get(names.BOX, ())))


def forget_box(name: str) -> None:
    """Read this object's box afresh next time (its mesh was edited)."""
    for key in [key for key in _BOXES if key[0] == name]:
        del _BOXES[key]


def _checked_box(obj: bpy.types.Object, matrix: np.ndarray | None = None,
                 dimensions: np.ndarray | None = None) -> np.ndarray:
    """The object's box (``matrix`` and ``dimensions``: its own, if already read)."""
    if matrix is None:
        matrix, dimensions = np.array(obj.matrix_world), np.array(obj.dimensions)
    key = _box_key(obj, matrix, dimensions)
    if obj.mode != "EDIT" and (box := _BOXES.get(key)) is not None:
        return box.copy()
    box = _read_box(obj, matrix)
    if len(_BOXES) >= _BOXES_MAX:
        _BOXES.clear()
    _BOXES[key] = box
    return box.copy()


def _read_box(obj: bpy.types.Object, matrix: np.ndarray) -> np.ndarray:
    box = remembered(obj, names.BOX, _world_box(obj, matrix))
    if np.any(box[3:] - box[:3] <= 0):
        raise SceneMapError(f"{obj.name}: has no size along an axis")
    if np.abs(box).max() > COORDINATE_LIMIT_M:
        raise SceneMapError(f"{obj.name}: lies outside -1e6..1e6 m")
    return box


def _colors(blocks: list[bpy.types.Object], object_rgba: np.ndarray) -> np.ndarray:
    """0-255 RGB per block: its first material's colour, else the object's colour
    (``object_rgba``, read for all at once); the remembered numbers where it is unchanged."""
    material_rgb = {material.as_pointer(): np.array(material.diffuse_color[:3], dtype=float)
                    for material in bpy.data.materials}
    rgb = np.array(object_rgba, dtype=float).reshape(-1, 4)[:, :3].copy()
    stored = np.full((len(blocks), 3), np.nan)
    for i, obj in enumerate(blocks):
        material = next((slot.material for slot in obj.material_slots if slot.material), None)
        if material is not None:
            rgb[i] = material_rgb[material.as_pointer()]
        if (remembered_rgb := obj.get(names.RGB)) is not None and len(remembered_rgb) == 3:
            stored[i] = remembered_rgb[:]
    rgb *= 255.0
    same = np.abs(stored - rgb).max(axis=1) <= COLOR_MATCH  # NaN (nothing remembered): False
    return np.where(same[:, None], stored, np.round(rgb, 3))


def _part_blocks() -> tuple[list[bpy.types.Object], np.ndarray, np.ndarray]:
    """The map's block objects in the collection's order, with their world matrices and
    object colours (read for all at once)."""
    part = bpy.data.collections.get(names.MAP_PART)
    if part is None:
        return [], np.zeros((0, 4, 4), np.float32), np.zeros((0, 4), np.float32)
    objects = list(part.objects)
    keep = [i for i, obj in enumerate(objects) if obj.type == "MESH"
            and obj.get(names.ROLE) not in (names.ROLE_BOUNDARY, names.ROLE_GROUND)]
    return ([objects[i] for i in keep], world_matrices(part.objects)[keep],
            read_all(part.objects, "color", 4)[keep])


def block_arrays() -> tuple[list[bpy.types.Object], np.ndarray, np.ndarray]:
    """The scene's blocks in the file's order (drawn blocks by their index, duplicates after
    their original, new ones last by name), with their world matrices (rows first) and object
    colours."""
    blocks, matrices, colors = _part_blocks()
    order = sorted(range(len(blocks)),
                   key=lambda i: (blocks[i].get(names.INDEX, math.inf), blocks[i].name))
    return [blocks[i] for i in order], matrices[order], colors[order]


def block_objects() -> list[bpy.types.Object]:
    """The scene's blocks, in the file's order (``block_arrays``)."""
    return block_arrays()[0]


def scene_map(settings) -> Map:
    """The map the scene shows now; SceneMapError naming the object that cannot be a block."""
    boundary = bpy.data.objects.get(names.BOUNDARY)
    if boundary is None:
        raise SceneMapError("no map in the scene: Load Map first")
    blocks, matrices, object_rgba = block_arrays()
    for obj in blocks + [boundary]:
        if obj.mode == "EDIT":  # vertices moved in Edit Mode reach the mesh only when asked
            obj.update_from_editmode()
    part = bpy.data.collections[names.MAP_PART].objects  # sizes after Edit Mode's update
    dimensions = {obj.name: size for obj, size in zip(part, read_all(part, "dimensions", 3))}
    boxes = np.array([_checked_box(obj, matrix, dimensions[obj.name])
                      for obj, matrix in zip(blocks, matrices)]).reshape(-1, 6)
    colors = _colors(blocks, object_rgba).reshape(-1, 3)
    markers = {name: np.array(obj.location, dtype=float) for name in names.MARKER_POINTS
               if (obj := bpy.data.objects.get(names.marker(name)))}
    markers = {name: remembered(boundary, names.remembered_point(name), point)
               for name, point in markers.items()}
    margin = (float32(settings.margin) if getattr(settings, "use_margin", False)
              else boundary.get(names.MAP_MARGIN))
    return Map(boundary=_checked_box(boundary), blocks=boxes, colors=colors,
               start=markers.get("start"), goal=markers.get("goal"), margin=margin,
               source=scene_source(boundary.get(names.SOURCE)))


def scene_source(file: str | None) -> str:
    """The name messages give the scene's map."""
    return f"{SCENE_SOURCE} ({Path(file).name} as edited)" if file else SCENE_SOURCE


def is_scene_source(name: str) -> bool:
    return name == SCENE_SOURCE or name.startswith(f"{SCENE_SOURCE} (")


def remember_mission(start, goal, map_margin: float | None, source: str) -> None:
    """Keep the file's start, goal, margin line and path on the boundary object (doubles)."""
    boundary = bpy.data.objects.get(names.BOUNDARY)
    if boundary is None:
        return
    for name, point in zip(names.MARKER_POINTS, (start, goal)):
        if point is not None:
            boundary[names.remembered_point(name)] = [float(v) for v in point]
    if map_margin is not None:
        boundary[names.MAP_MARGIN] = float(map_margin)
    boundary[names.SOURCE] = source


def remember_saved(saved: Map, source: str) -> None:
    """After saving: every object remembers the numbers now in the file (so that the next
    comparison and save are exact), in the file's order."""
    for index, (obj, box, rgb) in enumerate(zip(block_objects(), saved.blocks, saved.colors)):
        remember(obj, "block", box, index=index, rgb=rgb)
    boundary = bpy.data.objects[names.BOUNDARY]
    remember(boundary, names.ROLE_BOUNDARY, saved.boundary)
    for name in names.MARKER_POINTS:
        if names.remembered_point(name) in boundary:
            del boundary[names.remembered_point(name)]
    remember_mission(saved.start, saved.goal, saved.margin, source)


def _file_map(path: str) -> Map:
    """``read_map(path)``, parsed again only when the file changed (its identity, size or
    modification time): each re-plan compares the scene with the file, and parsing the city's
    1,213 blocks took 55 ms of a kept re-plan's 0.27 s."""
    try:
        info = os.stat(path)
    except OSError:
        return read_map(path)  # says what is wrong with it
    return _parsed(os.path.abspath(path), info.st_ino, info.st_size, info.st_mtime_ns)


@functools.lru_cache(maxsize=4)
def _parsed(path: str, inode: int, size: int, mtime_ns: int) -> Map:  # noqa: ARG001 - the key
    return read_map(path)


def differences(edited: Map, path: str) -> str:
    """How the scene's map differs from the file at ``path`` ("" when it does not, or when the
    file cannot be read: then there is nothing to compare with)."""
    try:
        original = _file_map(path)
    except QnavError:
        return ""
    found = []
    if not np.array_equal(edited.boundary, original.boundary):
        found.append("the boundary")
    before = Counter(tuple(box) for box in original.blocks)
    after = Counter(tuple(box) for box in edited.blocks)
    gone, new = sum((before - after).values()), sum((after - before).values())
    changed = min(gone, new)  # a moved or resized block is one gone and one new
    counts = [(changed, "changed"), (new - changed, "added"), (gone - changed, "deleted")]
    found += [f"{n} block{'s' if n > 1 else ''} {what}" for n, what in counts if n]
    if not (gone or new) and not np.allclose(edited.colors, original.colors, atol=1e-6):
        found.append("block colours")
    for name in ("start", "goal"):
        a, b = getattr(edited, name), getattr(original, name)
        if (a is None) != (b is None) or (a is not None and not np.array_equal(a, b)):
            found.append(f"the {name}")
    if edited.margin != original.margin:
        found.append("the margin")
    return ", ".join(found)


def save_map(settings, path: str) -> tuple[Path, Path | None]:
    """Write the scene's map to ``path`` (JSON for a ``.json`` name, else the course text)
    atomically, and let the objects remember it. A file already there is kept beside it as
    ``NAME.bak`` (or ``NAME.1.bak``, ...: an earlier backup is never overwritten); anything but a
    regular file or a new name is refused (``check_output_file``). Returns (written, backup or
    None)."""
    edited = scene_map(settings)
    try:
        target = check_output_file(path, force=True)
    except OutputError as err:
        raise SceneMapError(str(err)) from None
    if is_bundled(target):
        raise SceneMapError(f"{path}: is one of qnav's bundled maps (replaced by the next "
                            "update): save your map under another folder")
    text = to_json(edited) if target.suffix.lower() == ".json" else to_text(edited)
    backup = None
    if target.exists():
        try:
            backup = keep_backup(target)
        except (OSError, QnavError) as err:
            raise SceneMapError(f"{target}: cannot keep the old map beside it ({err})") from None
    try:
        write_text_atomic(target, text)
    except (OSError, QnavError) as err:
        raise SceneMapError(f"{path}: cannot write ({getattr(err, 'strerror', None) or err})") \
            from None
    remember_saved(edited, str(target))
    settings.map_path = str(target)  # the scene is this file now
    return target, backup


def is_bundled(path: Path) -> bool:
    """Whether ``path`` is one of the maps that come with qnav (``resources`` knows where)."""
    return path.resolve().parent == maps_dir().resolve()


def suggested_path(current: str) -> str:
    """Where Save Map proposes to write: the map's own file, unless it is a bundled map (then
    the same name beside the .blend file, or in the home folder)."""
    path = Path(current)
    if not is_bundled(path):
        return str(path)
    folder = Path(bpy.path.abspath("//")) if bpy.data.filepath else Path.home()
    return str(folder / f"{path.stem}_edited{path.suffix or '.txt'}")


def default_color() -> tuple[float, float, float, float]:
    """New blocks' colour: the maps' default grey."""
    return (*(c / 255.0 for c in DEFAULT_COLOR), 1.0)
