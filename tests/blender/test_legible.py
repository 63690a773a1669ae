"""Legible by default (issue 29 item 4, with issue 27 item 1's rules): the drone is seen at
mid-flight in the whole-map oblique camera of the city (1,213 blocks, where it was lost among
the buildings) and the forest, the path and trail are drawn thick in the map's own proportion,
and the tree is off until asked for. Rendered by the renderer's own code (``render.scene``),
Workbench, headless."""

from __future__ import annotations

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from bpy_extras.object_utils import world_to_camera_view  # noqa: E402

from blender_addon import names, work  # noqa: E402
from blender_addon.draw.drone import MARKER  # noqa: E402
from blender_addon.render import scene as render_scene  # noqa: E402
from blender_addon.render.options import render_options  # noqa: E402
from qnav_core.base.resources import maps_dir  # noqa: E402
from qnav_core.mission.run import MissionOptions, run_mission  # noqa: E402
from qnav_core.scene import legibility  # noqa: E402
from qnav_core.scene.drawing import drone_size  # noqa: E402
from qnav_core.world.maps import read_map  # noqa: E402

SIZE = (320, 180)
"""A small render (a third of issue 27's 960x540 in each direction), for speed."""
MIN_DRONE_PIXELS = 20
"""Pixels that must change when the drone is drawn, at 320x180: a spot about 5 px across (on
main the city's drone changed 10 and the forest's 2)."""
MARKER_REACH_PX = 12
"""The changed pixels lie within this many pixels of the drone's projected centre: the ring's
10 px diameter at 320x180 with the anti-aliasing's fringe."""
CHANGED = 0.02
"""A pixel counts as changed when a channel moves by more than this (0-1): above the renderer's
noise between two identical renders (zero in Workbench) and below any drawn object's contrast."""


@pytest.fixture(scope="module", params=["city", "forest"])
def mission(request):
    """The map's mission (its arrays) and the map itself, flown once for the module."""
    path = maps_dir() / f"{request.param}.txt"
    # An iteration budget, not the clock: a busy machine's 1 s found no path through the city.
    options = MissionOptions.of(seed=0, time_budget=None,
                                iterations={"city": 1500}.get(request.param, 3000))
    return request.param, run_mission(str(path), options).arrays(), read_map(str(path))


def render_rgb(scene, path) -> np.ndarray:
    """Render the scene's camera to ``path`` and read it back: (h, w, 3) floats, top row first."""
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(path))
    try:
        w, h = image.size
        pixels = np.empty(w * h * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    return pixels.reshape(h, w, 4)[::-1, :, :3]


def drone_objects() -> list:
    """The drone's drawn objects (its body, rotors and marker ring), not its trail."""
    part = bpy.data.collections[names.part_collection("drone")]
    return [o for o in part.all_objects if o.name != names.TRAIL]


def test_the_drone_is_seen_at_mid_flight_in_the_oblique_camera(mission, tmp_path):
    name, data, _ = mission
    scene = render_scene.prepare(data, render_options(resolution=SIZE, camera="oblique"))
    camera = render_scene.frames_as_png(scene, "oblique", 15)  # the video's parts and camera
    scene.frame_set((scene.frame_start + scene.frame_end) // 2)
    shown = render_rgb(scene, tmp_path / "shown.png")
    for obj in drone_objects():
        obj.hide_render = True
    hidden = render_rgb(scene, tmp_path / "hidden.png")
    changed = np.abs(shown - hidden).max(axis=-1) > CHANGED
    assert changed.sum() >= MIN_DRONE_PIXELS, f"{name}: {changed.sum()} pixels"
    # Independently: the change is where the camera sees the drone's centre.
    where = world_to_camera_view(scene, camera, bpy.data.objects[names.DRONE].matrix_world.translation)
    centre = np.array([where.x * SIZE[0], (1.0 - where.y) * SIZE[1]])
    rows, cols = np.nonzero(changed)
    reach = np.hypot(cols + 0.5 - centre[0], rows + 0.5 - centre[1])
    assert np.mean(reach <= MARKER_REACH_PX) > 0.9, f"{name}: changes away from the drone"
    # And the ring's yellow is in the picture only with the drone shown.
    assert yellow(shown).sum() >= MIN_DRONE_PIXELS // 2, f"{name}: {yellow(shown).sum()}"
    assert yellow(hidden).sum() == 0


def test_the_default_camera_keeps_the_drone_in_the_frame(mission):
    """Issue 27: the default camera at 960x540 is the whole-map oblique one on the forest, where
    the drone crosses it at about 2 px a frame, and the following one on the city, where it
    would cover a quarter of a pixel a frame; the drone's projected centre (Blender's own
    projection) is inside the picture at every frame, cuts included."""
    name, data, _ = mission
    scene = render_scene.prepare(data, render_options(resolution=(960, 540)))
    chosen = render_scene.video_camera(scene, "auto")
    assert chosen == {"city": "follow", "forest": "oblique"}[name]
    camera, drone = render_scene.camera(chosen), bpy.data.objects[names.DRONE]
    for obj in list(bpy.data.objects):  # only the two animated objects stay: a fast frame_set
        if obj not in (camera, drone):
            bpy.data.objects.remove(obj)
    outside = []
    for frame in range(scene.frame_start, scene.frame_end + 1):
        scene.frame_set(frame)
        where = world_to_camera_view(scene, camera, drone.matrix_world.translation)
        if not (where.z > 0 and 0.0 <= where.x <= 1.0 and 0.0 <= where.y <= 1.0):
            outside.append(frame)
    assert not outside, f"{name}: the drone is out of the picture at frames {outside[:10]}"


def yellow(rgb: np.ndarray) -> np.ndarray:
    """Pixels of the marker's hue as Workbench's studio light shades it (about 0.6, 0.56, 0.1 on
    the ring's lit side): red and green alike and well above blue; no map's colour (the city's
    blue-greys, the forest's browns of green at 0.6 of red) nor the ground's grey is."""
    r, g, b = (rgb[..., k] for k in range(3))
    return (r > 0.45) & (np.abs(r - g) < 0.12 * r) & (b < 0.4 * g)


def test_sizes_are_fractions_of_the_map_diagonal(mission):
    name, data, city_map = mission
    render_scene.prepare(data, render_options(resolution=SIZE, camera="oblique"))
    lo, hi = city_map.boundary[:3], city_map.boundary[3:]
    diagonal = math.sqrt(sum((b - a) ** 2 for a, b in zip(lo, hi)))  # from the map file itself
    curves = {n: bpy.data.objects[n].data.bevel_depth
              for n in ("qnav path", "qnav trajectory", names.TRAIL, "qnav tree")}
    assert curves["qnav path"] >= legibility.PATH_RADIUS * diagonal * (1 - 1e-6)
    assert curves["qnav path"] >= 0.002 * diagonal * (1 - 1e-6)  # the stated 0.2 %, as a number
    assert curves["qnav trajectory"] >= 0.0025 * diagonal * (1 - 1e-6)
    assert curves[names.TRAIL] >= 0.003 * diagonal * (1 - 1e-6)
    assert curves["qnav tree"] < curves["qnav path"] / 5  # dimmed: a haze, not a net
    ring = bpy.data.objects[MARKER]
    co = np.array([v.co[:] for v in ring.data.vertices])
    outer = np.hypot(co[:, 0], co[:, 1]).max()
    assert outer >= 0.015 * diagonal, f"{name}: ring {outer:.2f} m"
    span = drone_size(city_map.boundary)
    # A video rendered where it changes takes in this much round the drone: all of the ring.
    assert outer <= legibility.marker_reach(city_map.boundary, span) * (1 + 1e-6)
    body = [o for o in drone_objects() if o.name.endswith("rotor 0")][0]
    tip = np.hypot(*body.location[:2]) + max(v.co.length for v in body.data.vertices)
    assert outer > tip  # the ring goes round the rotors, not through them
    assert ring.show_in_front and ring.constraints[0].target == bpy.data.objects[names.DRONE]


def test_colours_are_bright_and_apart():
    def saturation(rgba):
        return max(rgba[:3]) - min(rgba[:3])

    for rgba in (legibility.PATH_RGBA, legibility.WAYPOINT_RGBA, legibility.TRAIL_RGBA,
                 legibility.MARKER_RGBA):
        assert saturation(rgba) > 0.8 and max(rgba[:3]) > 0.8
    assert saturation(legibility.TREE_RGBA) < 0.2  # grey-ish: dimmed
    path, waypoint = legibility.PATH_RGBA, legibility.WAYPOINT_RGBA
    assert path[0] > 0.9 and max(path[1:3]) < 0.1  # red
    assert waypoint[1] > 0.8 and max(waypoint[0], waypoint[2]) < 0.1  # green
    colours = [legibility.PATH_RGBA, legibility.TRAIL_RGBA, legibility.MARKER_RGBA]
    for i, a in enumerate(colours):
        for b in colours[i + 1:]:
            assert np.linalg.norm(np.subtract(a[:3], b[:3])) > 0.8


def test_the_tree_is_off_and_not_built_by_default(registered):
    s = registered.qnav
    assert s.draw_tree is False
    s.map_path = str(maps_dir() / "window.txt")
    work.plan_and_fly(registered, s)
    assert "qnav tree" not in bpy.data.objects
    assert not any(o.name.startswith("qnav tree") for o in bpy.data.objects)
    assert names.DRONE in bpy.data.objects and "qnav path" in bpy.data.objects
    s.draw_tree = True  # the toggle turns it on: drawn with the next plan
    work.plan_and_fly(registered, s)
    assert not bpy.data.objects["qnav tree"].hide_viewport
