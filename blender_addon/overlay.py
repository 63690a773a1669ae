"""The mission drawn as viewport overlays (issue 26 item 3, "drawing cost"): the search tree, the
path with its waypoints, the trajectory coloured by speed, the inflated shells and a preview
path, drawn by a ``SpaceView3D`` draw handler with Blender's ``gpu`` module instead of as
objects. A re-plan while editing then makes no data-blocks, and the viewport draws a few
batches instead of thousands of curve and mesh objects.

The state is module-level plain numpy data per layer, each with its version; the GPU batches
are built lazily by the draw callback, each kept until its own layer changes (a preview while
dragging rebuilds the preview's batch, not the city's tree and 29,000 shell vertices), and a
mission shown again keeps the layers its new arrays leave as they were (a kept re-plan: the
same tree, path and trajectory; the shells follow the moved block). In background mode (the
bpy module, ``blender -b``) no ``gpu`` call is ever made (there is no drawing there), but the
data API works: tests read what would be drawn (``drawn``). The panel's Show toggles
(``layers.LAYERS``) decide what is drawn, as they hide the objects.

Nothing here is saved in the .blend or undone: renders and saving need objects, which Keep as
Objects (``work.keep_objects``) makes from the overlay's mission.
"""

from __future__ import annotations

import itertools
import time
import traceback
from dataclasses import dataclass, field
from typing import Any

import bpy
import numpy as np

from qnav_core.scene import legibility
from qnav_core.scene.drawing import (
    SPEED_BINS,
    TRAJECTORY_SIMPLIFY,
    box_edge_ends,
    simplify_polyline,
    speed_runs,
    waypoint_corners,
)
from qnav_core.scene.legibility import (
    PATH_RGBA,
    TRAJECTORY_RADIUS,
    TREE_RGBA,
    WAYPOINT_RGBA,
    diagonal,
)

from . import compat
from .redraw import views as redraw_views

SHELL_RGBA = (0.95, 0.55, 0.15, 0.7)
"""The shells' wireframe: the objects' translucent orange, more opaque for thin lines."""
PREVIEW_RGBA = (1.0, 0.6, 0.0, 1.0)
"""A preview's free segments: orange, apart from the mission's red path."""
CUT_RGBA = (1.0, 0.0, 1.0, 1.0)
"""A preview's segments that cut an (inflated) block: magenta, the brightest colour no part
of the mission uses."""
PREVIEW_TRAJECTORY_RGBA = (1.0, 0.9, 0.35, 0.9)


@dataclass(frozen=True)
class Layer:
    """How one layer is drawn: ``LINES`` (pairs of points) or ``POINTS``, its width (px) and
    the Show toggle (``props``) that hides it (None: always shown)."""

    primitive: str
    width: float
    toggle: str | None


LAYERS: dict[str, Layer] = {
    "shells": Layer("LINES", 1.0, "draw_inflated"),
    "tree": Layer("LINES", 1.0, "draw_tree"),
    "path": Layer("LINES", 3.0, "show_path"),
    "trajectory": Layer("LINES", 4.0, "show_trajectory"),
    "waypoints": Layer("POINTS", 9.0, "show_path"),
    "preview_trajectory": Layer("LINES", 2.0, None),
    "preview": Layer("LINES", 4.0, None),
}
"""The layers in drawing order: the trajectory (thicker) over the path, so that the path shows
where the trajectory cuts a corner, as with the objects; the preview over the mission."""
MISSION_LAYERS = ("shells", "tree", "path", "trajectory", "waypoints")
PREVIEW_LAYERS = ("preview", "preview_trajectory")
POLYLINE_WIDER_THAN = 1.0
"""Lines wider than this (px) use the polyline shaders (core profiles ignore line widths)."""


@dataclass
class _State:
    """What the overlay holds: per layer its GPU vertices (``vertices``: (V, 3)) and either
    per-vertex colours ((V, 4)) or one colour (``colors``); ``data`` the arrays ``drawn``
    reports; ``arrays`` the mission shown (for Keep as Objects). ``version`` counts the
    changes; the batches are of ``built``'s."""

    vertices: dict[str, np.ndarray] = field(default_factory=dict)
    colors: dict[str, Any] = field(default_factory=dict)
    data: dict[str, np.ndarray] = field(default_factory=dict)
    arrays: dict | None = None
    version: int = 0
    versions: dict[str, int] = field(default_factory=dict)
    """Per layer, the number of its vertices' and colours' last change (``_EDITS``)."""
    sources: dict[str, tuple] = field(default_factory=dict)
    """Per mission layer, the arrays it was made from (``_unchanged``)."""
    built: dict[str, int] = field(default_factory=dict)
    """Per layer, the version its batch in ``batches`` was built from."""
    batches: dict = field(default_factory=dict)
    draws: int = 0
    seconds: float = 0.0
    build_seconds: float = 0.0
    error: str = ""
    failures: int = 0
    handle: Any = None


STATE = _State()
_EDITS = itertools.count(1)
"""Each change of a layer's vertices takes the next number as its version."""


# --- the data API (works in background mode)


def segments(points: np.ndarray) -> np.ndarray:
    """A polyline (N, 3) as line segments' ends (2 (N - 1), 3)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) < 2:
        return np.zeros((0, 3))
    return np.repeat(points, 2, axis=0)[1:-1]


def tree_segments(nodes: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """The tree's edges as segment ends (2E, 3): each child's parent, then the child."""
    nodes = np.asarray(nodes, dtype=float).reshape(-1, 3)
    parents = np.asarray(parents).astype(int)
    children = np.flatnonzero(parents >= 0)
    ends = np.empty((2 * len(children), 3))
    ends[0::2] = nodes[parents[children]]
    ends[1::2] = nodes[children]
    return ends


def trajectory_colors(pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """Each segment's colour (M - 1, 4): its speed bin's, binned as the objects' splines are
    (``speed_runs``), so that the overlay and the objects agree."""
    runs, bins = speed_runs(pos, vel)
    if not runs:
        return np.zeros((0, 4))
    return np.concatenate([np.tile(legibility.speed_rgba(k, SPEED_BINS), (len(run) - 1, 1))
                           for run, k in zip(runs, bins)])


def _set(layer: str, vertices: np.ndarray, colors: Any) -> None:
    STATE.vertices[layer] = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
    STATE.colors[layer] = colors
    STATE.versions[layer] = next(_EDITS)


def _drop(layers: tuple[str, ...], keys: tuple[str, ...]) -> None:
    for layer in layers:
        STATE.vertices.pop(layer, None)
        STATE.colors.pop(layer, None)
        STATE.sources.pop(layer, None)
        STATE.versions[layer] = next(_EDITS)
    for key in keys:
        STATE.data.pop(key, None)


LAYER_KEYS = {"tree": ("tree",), "path": ("path", "waypoints"), "waypoints": (),
              "trajectory": ("trajectory", "trajectory_rgba"), "shells": ("shells",)}
"""The ``drawn`` keys each mission layer fills."""


def _unchanged(layer: str, *sources) -> bool:
    """Whether ``layer`` is held and was made from these very arrays (the same objects: a kept
    re-plan's mission shares its plan, trajectory and flight with the one before) or from equal
    ones (``sources`` that are plain numbers or small tuples compare by value); else the layer is
    dropped and its new sources remembered, for the caller to make it again."""
    held = STATE.sources.get(layer)
    if held is not None and len(held) == len(sources) and all(
            a is b or (not isinstance(a, np.ndarray) and a == b) for a, b in zip(held, sources)):
        return True
    _drop((layer, "waypoints") if layer == "path" else (layer,), LAYER_KEYS[layer])
    STATE.sources[layer] = sources
    return False


def _changed(redraw: bool = True) -> None:
    STATE.version += 1
    if redraw:
        redraw_views()


def show_mission(arrays: dict, *, tree: bool = True, path: bool = True, trajectory: bool = True,
                 shells: bool = True) -> dict[str, int]:
    """Show a mission's arrays (``Mission.arrays()``) as the overlay's mission layers, replacing
    the last mission's (the preview stays): the tree's edges, the path with its corners as
    points, the trajectory coloured by speed, the blocks' shells grown by the margin. Returns
    the counts the object builders report (tree edges, waypoints, shells)."""
    STATE.arrays = arrays
    counts: dict[str, int] = {}
    nodes, parents = arrays.get("tree_nodes"), arrays.get("tree_parents")
    if not (tree and nodes is not None):
        _drop(("tree",), LAYER_KEYS["tree"])
    elif not _unchanged("tree", nodes, parents):
        ends = tree_segments(nodes, parents)
        STATE.data["tree"] = ends
        _set("tree", ends, TREE_RGBA)
    if "tree" in STATE.vertices:
        counts["tree_edges"] = len(STATE.vertices["tree"]) // 2
    waypoints = arrays.get("waypoints")
    if not (path and waypoints is not None and len(waypoints) >= 2):
        _drop(("path", "waypoints"), LAYER_KEYS["path"])
    elif not _unchanged("path", waypoints):
        waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        corners = waypoint_corners(waypoints)
        STATE.data["path"], STATE.data["waypoints"] = waypoints.copy(), corners
        _set("path", segments(waypoints), PATH_RGBA)
        _set("waypoints", corners, WAYPOINT_RGBA)
    if "waypoints" in STATE.vertices:
        counts["waypoints"] = len(STATE.vertices["waypoints"])
    pos, vel = arrays.get("pos_des"), arrays.get("vel_des")
    if not (trajectory and pos is not None):
        _drop(("trajectory",), LAYER_KEYS["trajectory"])
    elif not _unchanged("trajectory", pos, vel, tuple(np.asarray(arrays["boundary"]).tolist())):
        _show_trajectory(arrays)
    blocks = np.asarray(arrays.get("blocks", ()), dtype=float).reshape(-1, 6)
    margin = float(arrays.get("margin", 0.0))
    margin = 0.0 if np.isnan(margin) else margin
    if not (shells and len(blocks)):
        _drop(("shells",), LAYER_KEYS["shells"])
    elif not _unchanged("shells", blocks.tobytes(), margin):  # blocks by value: a moved one
        ends = box_edge_ends(np.c_[blocks[:, :3] - margin, blocks[:, 3:] + margin])
        STATE.data["shells"] = ends
        _set("shells", ends, SHELL_RGBA)
    if "shells" in STATE.vertices:
        counts["inflated"] = len(blocks)
    _changed()
    return counts


def _show_trajectory(arrays: dict) -> None:
    """The trajectory's samples and segment colours (``drawn``); drawn as the objects' curve
    is, each speed run without the samples within ``TRAJECTORY_SIMPLIFY`` of the tube's radius
    of a straighter line (the city's 12,000 samples are a few hundred vertices)."""
    pos = np.asarray(arrays["pos_des"], dtype=float).reshape(-1, 3)
    if len(pos) < 2:
        return
    vel = arrays.get("vel_des")
    vel = np.zeros_like(pos) if vel is None else np.asarray(vel, dtype=float).reshape(-1, 3)
    STATE.data["trajectory"] = pos.copy()
    STATE.data["trajectory_rgba"] = trajectory_colors(pos, vel)
    tolerance = TRAJECTORY_SIMPLIFY * TRAJECTORY_RADIUS * diagonal(arrays["boundary"])
    runs, bins = speed_runs(pos, vel)
    ends = [segments(run[simplify_polyline(run, tolerance)]) for run in runs]
    rgba = [np.tile(legibility.speed_rgba(k, SPEED_BINS), (len(e), 1)) for e, k in zip(ends, bins)]
    _set("trajectory", np.concatenate(ends), np.concatenate(rgba))


def show_preview(path: np.ndarray, cut: np.ndarray, trajectory: np.ndarray | None = None, *,
                 redraw: bool = True) -> None:
    """A preview path (K, 3) while dragging, drawn over the mission: segment i in the preview
    colour, or the colliding colour where ``cut[i]`` (K - 1 verdicts); optionally a preview
    trajectory (T, 3) as a thin line. ``redraw`` False: plain data only, no Blender call (a
    preview's worker thread publishes it so; the drag's own redraws show it)."""
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    cut = np.asarray(cut, dtype=bool).reshape(-1)
    if len(cut) != max(len(path) - 1, 0):
        raise ValueError(f"cut: {len(cut)} verdicts for a path of {len(path)} points"
                         f" (expected {max(len(path) - 1, 0)})")
    _drop(PREVIEW_LAYERS, ("preview", "preview_cut", "preview_trajectory"))
    STATE.data["preview"], STATE.data["preview_cut"] = path.copy(), cut.copy()
    rgba = np.where(cut[:, None], CUT_RGBA, PREVIEW_RGBA)
    _set("preview", segments(path), np.repeat(rgba, 2, axis=0))
    if trajectory is not None and len(trajectory) >= 2:
        trajectory = np.asarray(trajectory, dtype=float).reshape(-1, 3)
        STATE.data["preview_trajectory"] = trajectory.copy()
        _set("preview_trajectory", segments(trajectory), PREVIEW_TRAJECTORY_RGBA)
    _changed(redraw)


def clear_preview() -> None:
    """Remove the preview (the mission layers stay)."""
    _drop(PREVIEW_LAYERS, ("preview", "preview_cut", "preview_trajectory"))
    _changed()


def clear_mission() -> None:
    """Remove the mission layers (objects replace them; the preview stays)."""
    _drop(MISSION_LAYERS, ("tree", "path", "waypoints", "trajectory", "trajectory_rgba",
                           "shells"))
    STATE.arrays = None
    _changed()


def clear() -> None:
    """Remove everything the overlay holds."""
    _drop(tuple(LAYERS), tuple(STATE.data))
    STATE.arrays = None
    _changed()


def drawn(visible: bool = False) -> dict[str, np.ndarray]:
    """What the overlay holds now (copies): ``tree`` (2E, 3) segment ends, ``path`` (N, 3) the
    waypoints, ``waypoints`` (C, 3) its corners (the points), ``trajectory`` (M, 3) and
    ``trajectory_rgba`` (M - 1, 4), ``shells`` (24 B, 3) edge ends, ``preview`` (K, 3),
    ``preview_cut`` (K - 1,), ``preview_trajectory`` (T, 3). ``visible``: only what the
    scene's Show toggles let the viewport draw."""
    shown = visible_layers(bpy.context.scene) if visible else None
    owner = {"trajectory_rgba": "trajectory", "preview_cut": "preview"}
    return {key: value.copy() for key, value in STATE.data.items()
            if shown is None or owner.get(key, key) in shown}


def mission() -> dict | None:
    """The arrays of the mission the overlay shows (None: none)."""
    return STATE.arrays


def draws() -> int:
    """How many times the draw callback drew something."""
    return STATE.draws


def draw_seconds() -> tuple[float, float]:
    """The draw callback's time (s) over the ``draws`` that drew (its CPU side: issuing the
    batches, building them after a change), and the part of it spent building batches."""
    return STATE.seconds, STATE.build_seconds


def error() -> str:
    """The first error the draw callback met ("" if none); ``failures`` counts them all."""
    return STATE.error


def failures() -> int:
    return STATE.failures


def visible_layers(scene) -> set[str]:
    """The layers held that the scene's Show toggles let the viewport draw."""
    settings = getattr(scene, "qnav", None)
    return {name for name in STATE.vertices
            if LAYERS[name].toggle is None or settings is None
            or getattr(settings, LAYERS[name].toggle, True)}


# --- drawing (a window's GPU context only)


def _batches() -> dict[str, tuple]:
    """Per layer, in drawing order: (shader, batch, uniform colour or None, whether the shader
    sizes points), each built once per version of its layer."""
    stale = [name for name in LAYERS if STATE.built.get(name) != STATE.versions.get(name)]
    if stale:
        from gpu_extras.batch import batch_for_shader

        start = time.perf_counter()
        for name in stale:
            STATE.built[name] = STATE.versions.get(name)
            STATE.batches.pop(name, None)
            vertices = STATE.vertices.get(name)
            if vertices is None or not len(vertices):
                continue
            layer, colors = LAYERS[name], STATE.colors[name]
            uniform = not isinstance(colors, np.ndarray)
            sized = False
            if layer.primitive == "POINTS":
                shader, sized = compat.point_shader()
            else:
                shader = compat.builtin_shader(_shader_kind(layer, uniform))
            content: dict[str, Any] = {"pos": vertices}
            if not uniform:
                content["color"] = np.ascontiguousarray(colors, dtype=np.float32)
            STATE.batches[name] = (shader, batch_for_shader(shader, layer.primitive, content),
                                   tuple(colors) if uniform else None, sized)
        STATE.build_seconds += time.perf_counter() - start
    return {name: STATE.batches[name] for name in LAYERS if name in STATE.batches}


def _shader_kind(layer: Layer, uniform: bool) -> str:
    colour = "UNIFORM_COLOR" if uniform else "SMOOTH_COLOR"
    return ("POLYLINE_" if layer.width > POLYLINE_WIDER_THAN else "") + colour


def _draw() -> bool:
    """Draw the visible layers into the current 3D View; whether anything was drawn."""
    if bpy.app.background or not STATE.vertices:
        return False
    shown = visible_layers(bpy.context.scene)
    batches = {name: b for name, b in _batches().items() if name in shown}
    if not batches:
        return False
    import gpu

    region = bpy.context.region
    viewport = (float(region.width), float(region.height)) if region is not None else (1.0, 1.0)
    was = _gpu_state(gpu)
    gpu.state.blend_set("ALPHA")
    gpu.state.depth_test_set("LESS_EQUAL")
    gpu.state.depth_mask_set(False)  # the layers never hide one another: drawing order does
    try:
        for name, (shader, batch, rgba, sized) in batches.items():
            layer = LAYERS[name]
            shader.bind()
            if rgba is not None:
                shader.uniform_float("color", rgba)
            if layer.primitive == "POINTS":
                gpu.state.point_size_set(layer.width)
                if sized:
                    shader.uniform_float("size", layer.width)
            elif layer.width > POLYLINE_WIDER_THAN:
                shader.uniform_float("viewportSize", viewport)
                shader.uniform_float("lineWidth", layer.width)
            batch.draw(shader)
    finally:
        gpu.state.point_size_set(1.0)
        gpu.state.blend_set(was.get("blend", "NONE"))
        gpu.state.depth_test_set(was.get("depth_test", "NONE"))
        gpu.state.depth_mask_set(was.get("depth_mask", True))
    return True


def _gpu_state(gpu) -> dict:
    """The state the overlay changes, as Blender left it (where this Blender can say)."""
    return {key: getattr(gpu.state, f"{key}_get")() for key in ("blend", "depth_test", "depth_mask")
            if hasattr(gpu.state, f"{key}_get")}


def draw_callback() -> None:
    """The draw handler: draws, counts, and records (and prints once) an error instead of
    raising it into Blender's drawing every frame."""
    start = time.perf_counter()
    try:
        if _draw():
            STATE.draws += 1
            STATE.seconds += time.perf_counter() - start
    except Exception:  # noqa: BLE001 - a draw handler must never raise
        STATE.failures += 1
        if not STATE.error:
            STATE.error = traceback.format_exc()
            print(f"qnav overlay: drawing failed (reported once):\n{STATE.error}")


@bpy.app.handlers.persistent
def on_file_loaded(*_args) -> None:
    """Another .blend opened: the overlay's mission was the last file's."""
    clear()


HANDLERS = (("load_post", on_file_loaded),)
"""Undo and redo are ``replan.on_undo_redo``'s: the overlay follows the scene's drawn key."""


def register() -> None:
    if STATE.handle is None:
        STATE.handle = bpy.types.SpaceView3D.draw_handler_add(draw_callback, (), "WINDOW",
                                                              "POST_VIEW")
    for kind, handler in HANDLERS:
        getattr(bpy.app.handlers, kind).append(handler)


def unregister() -> None:
    if STATE.handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(STATE.handle, "WINDOW")
        STATE.handle = None
    for kind, handler in HANDLERS:
        if handler in getattr(bpy.app.handlers, kind):
            getattr(bpy.app.handlers, kind).remove(handler)
    clear()
    STATE.batches, STATE.built = {}, {}
