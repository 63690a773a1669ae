"""Change windows: a fixed camera's video, each frame rendered only in the window of pixels
that can differ from the frame before (the drone at both frames and its trail's new piece, in
Cycles their shadows too) and pasted into the frame before, then encoded once with ffmpeg.

A window is the whole frame's pixels: Workbench's through a camera narrowed to it
(``SubWindowCamera``: sensor and shift, the same anti-aliasing jitter), Cycles' through a render
border (the same sampling noise).
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

from qnav_core.scene.hud import Marker, Overlay, draw_marker
from qnav_core.scene.video import encode_stream

from .. import names
from ..draw.team import drone_rings, drone_roots
from .scene import SUN_DIRECTION, Progress, frames_as_png

WINDOW_PAD_PX = 16
"""Pixels rendered around what changes between two frames: the anti-aliasing filter and
Workbench's cavity read neighbours, so only the inner part of a window is kept."""
WINDOW_KEEP_PX = 6
"""Pixels kept around what changes (inside ``WINDOW_PAD_PX``)."""
FULL_FRAME_FRACTION = 0.5
"""A window larger than this fraction of the frame is rendered as a whole frame."""
DRONE_REACH = 0.6
"""The drone's reach from its centre, in drone sizes (rotor tips are at 0.57)."""


@dataclass(frozen=True)
class Window:
    """A pixel rectangle of the frame, ``x0 <= x < x1``, ``y0 <= y < y1``, y from the top."""

    x0: int
    y0: int
    x1: int
    y1: int

    @property
    def area(self) -> int:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    def grown(self, pad: int, width: int, height: int) -> Window:
        return Window(max(self.x0 - pad, 0), max(self.y0 - pad, 0), min(self.x1 + pad, width),
                      min(self.y1 + pad, height))


def changed_window(scene: bpy.types.Scene, camera: bpy.types.Object, centres, reach: float,
                   width: int, height: int, shadow_floor: float | None = None) -> Window | None:
    """The pixels a fixed camera sees change between two frames: the box of cubes of half-size
    ``reach`` about the drone's centres at both (the trail's new piece lies between them) and,
    with ``shadow_floor`` (the floor's height, m), the cubes' shadows: their sweep along the
    sun's direction down to the floor, on which every shadow of them falls. None if any corner
    is behind the camera."""
    from bpy_extras.object_utils import world_to_camera_view

    sun = Vector(SUN_DIRECTION).normalized()
    corners = []
    for centre in centres:
        for dx in (-reach, reach):
            for dy in (-reach, reach):
                for dz in (-reach, reach):
                    corner = Vector(centre) + Vector((dx, dy, dz))
                    corners.append(corner)
                    if shadow_floor is not None and corner.z > shadow_floor:
                        corners.append(corner + sun * ((shadow_floor - corner.z) / sun.z))
    xs, ys = [], []
    for corner in corners:
        ndc = world_to_camera_view(scene, camera, corner)
        if ndc.z <= 0:
            return None
        xs.append(ndc.x * width)
        ys.append((1.0 - ndc.y) * height)
    x0, x1 = max(int(math.floor(min(xs))), 0), min(int(math.ceil(max(xs))), width)
    y0, y1 = max(int(math.floor(min(ys))), 0), min(int(math.ceil(max(ys))), height)
    if x1 <= x0 or y1 <= y0:
        return Window(0, 0, 0, 0)  # off screen: nothing changes
    return Window(x0, y0, x1, y1)


class SubWindowCamera:
    """The scene's camera narrowed to a pixel window of its frame: the render resolution is the
    window's, and the sensor (or orthographic scale) and shift are set so that every pixel of
    the window is exactly that pixel of the whole frame (same size, same place, same
    anti-aliasing jitter); in Cycles, a render border. ``restore`` puts everything back."""

    def __init__(self, scene: bpy.types.Scene, camera: bpy.types.Object):
        self.scene, self.data = scene, camera.data
        render = scene.render
        self.size = (render.resolution_x, render.resolution_y)
        data = self.data
        self.saved = (data.sensor_fit, data.sensor_width, data.ortho_scale, data.shift_x,
                      data.shift_y)
        width, height = self.size
        fit = data.sensor_fit if data.sensor_fit != "AUTO" else (
            "HORIZONTAL" if width >= height else "VERTICAL")
        along = width if fit == "HORIZONTAL" else height
        sensor = data.sensor_width if fit == "HORIZONTAL" or data.sensor_fit == "AUTO" else data.sensor_height
        self.pixel_sensor = sensor / along  # mm of sensor per pixel
        self.pixel_ortho = data.ortho_scale / along  # m of view per pixel
        # The frame's shift in pixels: Blender measures it in the fitted dimension (the longer
        # one with AUTO).
        self.centre_px = (data.shift_x * along, data.shift_y * along)

    def narrow(self, window: Window) -> None:
        width, height = self.size
        if self.scene.render.engine == "CYCLES":
            # Cycles renders a border alone, in the whole frame's pixel coordinates: the same
            # pixels, sampling noise included (Workbench draws the whole frame for a border).
            render = self.scene.render
            render.use_border, render.use_crop_to_border = True, True
            render.border_min_x, render.border_max_x = window.x0 / width, window.x1 / width
            render.border_min_y = 1.0 - window.y1 / height  # the border's y is up
            render.border_max_y = 1.0 - window.y0 / height
            return
        w, h = window.x1 - window.x0, window.y1 - window.y0
        data, render = self.data, self.scene.render
        render.resolution_x, render.resolution_y = w, h
        data.sensor_fit = "HORIZONTAL"
        data.sensor_width = self.pixel_sensor * w
        data.ortho_scale = self.pixel_ortho * w
        cx = (window.x0 + window.x1) / 2 - width / 2
        cy = height / 2 - (window.y0 + window.y1) / 2  # shift's y is up
        # Blender's shift is in units of the fitted dimension (here the width)
        data.shift_x = (self.centre_px[0] + cx) / w
        data.shift_y = (self.centre_px[1] + cy) / w

    def restore(self) -> None:
        data, render = self.data, self.scene.render
        render.use_border = False
        render.resolution_x, render.resolution_y = self.size
        (data.sensor_fit, data.sensor_width, data.ortho_scale, data.shift_x,
         data.shift_y) = self.saved


def render_pixels(scene: bpy.types.Scene, scratch: Path) -> np.ndarray:
    """Render the scene's current frame and return its pixels, (h, w, 3) uint8, top row first."""
    scene.render.filepath = str(scratch)
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(scratch), check_existing=False)
    try:
        w, h = image.size
        pixels = np.empty(w * h * image.channels, dtype=np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    rgb = pixels.reshape(h, w, -1)[::-1, :, :3]
    return np.rint(rgb * 255.0).astype(np.uint8)


def render_video_incremental(scene: bpy.types.Scene, path: Path, camera: str, frames,
                             reach: float, shadow_floor: float | None = None,
                             progress: Progress | None = None, overlay: Overlay | None = None,
                             title: bool = False, always_whole: bool = False,
                             drone_span: float = 0.0,
                             ring_colours: list[tuple[int, int, int]] | None = None) -> Path:
    """The video of a camera, each frame rendered only where it differs from the frame before
    (a window about the drone at both frames; see ``changed_window``) and pasted into it, the
    first frame whole and every frame at which the camera moved (the chase camera, the
    following camera's cuts; every frame with ``always_whole``); then encoded once with ffmpeg
    in Blender's video settings (``qnav_core.scene.video.encode_stream``). The same picture as
    ``render_video`` at a fraction of the pixels: Workbench's time per frame goes with the
    pixels it renders. ``reach`` (m): how far from the drone's centre anything of the drone or
    its trail's new piece is drawn; ``shadow_floor``: the floor's height, for engines that cast
    the sun's shadows (Cycles).

    With an ``overlay`` (``qnav_core.scene.hud``), each frame's pixels get it burnt in before
    encoding (the clean pixels stay the base the next window is pasted into), the drone's
    marker where the camera sees it (the 3D ring is hidden: the overlay's replaces it), and,
    with ``title``, the title card before the first frame; ``drone_span`` (m) is the drawn
    drone's, which the marker goes round. A team's drones each get a window and a ring in
    their ``ring_colours`` (0-255, in ``drone_roots``' order)."""
    first, last = frames or (scene.frame_start, scene.frame_end)
    cam = frames_as_png(scene, camera, compression=0)  # read back at once: no squeezing
    scene.render.use_border = False
    width, height = scene.render.resolution_x, scene.render.resolution_y
    sub = SubWindowCamera(scene, cam)
    total = last - first + 1
    drones, rings = drone_roots(), drone_rings()
    ring_hidden = [ring.hide_render for ring in rings]
    for ring in rings if overlay is not None and overlay.options.marker else ():
        ring.hide_render = True
    with tempfile.TemporaryDirectory(prefix="qnav-frame-") as temp, \
            encode_stream(path, width, height, scene.render.fps) as stream:
        scratch = Path(temp) / "window.png"
        frame, before, view = None, None, None
        try:
            for k in range(first, last + 1):
                scene.frame_set(k)
                now = [tuple(drone.matrix_world.translation) for drone in drones]
                moved = view is not None and cam.matrix_world != view
                view = cam.matrix_world.copy()
                windows = None if frame is None or moved or always_whole else [
                    changed_window(scene, cam, (b, n), reach, width, height, shadow_floor)
                    for b, n in zip(before, now)]
                before = now
                frame = _next_frame(scene, sub, frame, windows, scratch)
                if overlay is None:
                    stream.write(frame)
                else:
                    _write_overlaid(stream, overlay, frame, k, title and k == first,
                                    [drone_marker(scene, cam, drone, drone_span, width, height)
                                     for drone in drones], ring_colours)
                if progress is not None:
                    progress(k - first + 1, total, f"frame {k}")
        finally:
            sub.restore()
            for ring, hidden in zip(rings, ring_hidden):
                ring.hide_render = hidden
    return path


def _next_frame(scene: bpy.types.Scene, sub: SubWindowCamera, frame: np.ndarray | None,
                windows: list[Window | None] | None, scratch: Path) -> np.ndarray:
    """The scene's frame: rendered whole without ``windows`` (the first frame, a moved
    camera), with a drone behind the camera, or where the windows cover more than
    ``FULL_FRAME_FRACTION`` of it; else the frame before with each window rendered into it."""
    height, width = (frame.shape[:2] if frame is not None else (0, 0))
    if windows is None or None in windows or sum(
            w.area for w in windows) > FULL_FRAME_FRACTION * width * height:
        return render_pixels(scene, scratch)
    for window in windows:
        if window.area > 0:
            _paste_window(scene, sub, frame, window, scratch)
    return frame


def _write_overlaid(stream, overlay: Overlay, frame: np.ndarray, k: int, title: bool,
                    markers: list[Marker | None],
                    colours: list[tuple[int, int, int]] | None = None) -> None:
    """Frame ``k`` with its overlay burnt in (after the title card, if ``title``): one
    drone's marker by the overlay, a team's rings in their ``colours`` under the HUD."""
    if title:
        card = overlay.title(frame)
        for _ in range(overlay.title_frames()):
            stream.write(card)
    if colours is None:
        stream.write(overlay.apply(frame, k, markers[0]))
        return
    ringed = frame.copy()
    if overlay.options.marker:
        for marker, rgb in zip(markers, colours):
            if marker is not None:
                draw_marker(ringed, marker, overlay.unit, rgb)
    stream.write(overlay.apply(ringed, k, None))


MAX_OCCLUDERS = 8
"""How many objects that are not buildings (the trail, the path, hidden shells) a ray from the
camera to the drone passes through before it stops looking for a building in the way."""


def drone_marker(scene: bpy.types.Scene, cam: bpy.types.Object, drone: bpy.types.Object,
                 span: float, width: int, height: int) -> Marker | None:
    """Where the camera sees the drone (None if behind it): its pixel, its drawn span in pixels
    and whether a map block stands between them (a ray cast from the camera)."""
    from bpy_extras.object_utils import world_to_camera_view

    centre = drone.matrix_world.translation.copy()
    ndc = world_to_camera_view(scene, cam, centre)
    if ndc.z <= 0:
        return None
    right = cam.matrix_world.to_3x3() @ Vector((1.0, 0.0, 0.0))
    side = world_to_camera_view(scene, cam, centre + right * span)
    span_px = abs(side.x - ndc.x) * width
    return Marker(ndc.x * width, (1.0 - ndc.y) * height, span_px,
                  _hidden(scene, cam.matrix_world.translation, centre, span))


def _hidden(scene: bpy.types.Scene, eye: Vector, centre: Vector, span: float) -> bool:
    """Whether a map block stands between ``eye`` and the drone at ``centre``."""
    map_part = bpy.data.collections.get(names.part_collection("map"))
    if map_part is None:
        return False
    depsgraph = bpy.context.evaluated_depsgraph_get()
    direction = centre - eye
    distance = direction.length - span
    direction.normalize()
    origin = eye.copy()
    for _ in range(MAX_OCCLUDERS):
        if distance <= 0:
            return False
        hit, where, _normal, _index, obj, _matrix = scene.ray_cast(depsgraph, origin, direction,
                                                                   distance=distance)
        if not hit:
            return False
        name = obj.original.name if obj is not None else ""
        if name in map_part.objects and name not in (names.BOUNDARY, names.GROUND):
            return True
        step = (where - origin).length + 1e-4
        origin, distance = where + direction * 1e-4, distance - step
    return False


def _paste_window(scene: bpy.types.Scene, sub: SubWindowCamera, frame: np.ndarray,
                  window: Window, scratch: Path) -> None:
    """Render ``window`` (grown by ``WINDOW_PAD_PX``) alone and paste its inner part (grown by
    ``WINDOW_KEEP_PX``) into ``frame``."""
    height, width = frame.shape[:2]
    outer = window.grown(WINDOW_PAD_PX, width, height)
    keep = window.grown(WINDOW_KEEP_PX, width, height)
    sub.narrow(outer)
    try:
        pixels = render_pixels(scene, scratch)
    finally:
        sub.restore()  # the next window is found in the whole frame's view
    frame[keep.y0:keep.y1, keep.x0:keep.x1] = pixels[
        keep.y0 - outer.y0:keep.y1 - outer.y0, keep.x0 - outer.x0:keep.x1 - outer.x0]
