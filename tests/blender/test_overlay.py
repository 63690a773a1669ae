"""The mission as a viewport overlay (issue 26 item 3), in the bpy module: what the overlay holds
(it makes no gpu call here: drawing needs a window, test_overlay_window.py), a re-plan's
drawing that makes no data-blocks and flies the drone's own objects, Keep as Objects, and the
Show toggles. Expected arrays are computed here from the mission's own arrays."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import blender_addon  # noqa: E402
from blender_addon import names, overlay, replan, work  # noqa: E402
from qnav_core.base.resources import maps_dir  # noqa: E402
from qnav_core.scene.drawing import SPEED_BINS, flight_frames, speed_bins, waypoint_corners  # noqa: E402
from qnav_core.scene.legibility import speed_rgba  # noqa: E402

KINDS = ("objects", "meshes", "curves", "materials", "actions", "cameras", "collections")
DRAWN_PARTS = ("tree", "path", "trajectory", "inflated")


@pytest.fixture
def editor():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender_addon.register()
    scene = bpy.context.scene
    scene.qnav.map_path = str(maps_dir() / "window.txt")
    work.load_map(scene, scene.qnav)
    yield scene
    blender_addon.unregister()
    bpy.ops.wm.read_factory_settings(use_empty=True)


def census() -> dict[str, set[int]]:
    """Every data-block of the kinds qnav makes, by its pointer (counted here, not by qnav)."""
    return {kind: {block.as_pointer() for block in getattr(bpy.data, kind)} for kind in KINDS}


def part_objects(part: str) -> list[str]:
    found = bpy.data.collections.get(names.part_collection(part))
    return [] if found is None else [obj.name for obj in found.all_objects]


def replan_after_moving(scene, dx: float) -> dict:
    """Move block 0 by ``dx`` and re-plan as Re-plan on change does (its run, then its
    drawing)."""
    bpy.data.objects[names.block(0)].location.x += dx
    bpy.context.view_layer.update()
    replan.start(scene)
    built = replan.finish(scene, timeout=120)
    assert built is not None, scene.qnav.status
    return built


def test_show_mission_holds_the_missions_own_arrays(editor):
    data = work.prepare(editor.qnav).fly().arrays()
    counts = overlay.show_mission(data)
    held = overlay.drawn()
    assert np.array_equal(held["path"], data["waypoints"])
    assert np.array_equal(held["waypoints"], waypoint_corners(np.asarray(data["waypoints"])))
    assert counts["waypoints"] == len(held["waypoints"])
    parents = np.asarray(data["tree_parents"])
    children = np.flatnonzero(parents >= 0)
    assert held["tree"].shape == (2 * len(children), 3) and counts["tree_edges"] == len(children)
    assert np.array_equal(held["tree"][0::2], data["tree_nodes"][parents[children]])
    assert np.array_equal(held["tree"][1::2], data["tree_nodes"][children])
    assert np.array_equal(held["trajectory"], data["pos_des"])
    # Segment i's colour: the speed bin of the run it is in (the objects' splines), which is
    # the bin of the run's first sample; bins are the same scale as the objects' materials.
    bins = speed_bins(np.asarray(data["vel_des"]))
    starts = np.r_[0, np.flatnonzero(np.diff(bins)) + 1]
    run_of = np.searchsorted(starts, np.arange(len(bins) - 1), side="right") - 1
    want = np.array([speed_rgba(int(bins[starts[r]]), SPEED_BINS) for r in run_of])
    assert np.allclose(held["trajectory_rgba"], want)
    # Drawn as the objects' curve is: fewer vertices, each one of the samples, in its colours.
    vertices = overlay.STATE.vertices["trajectory"]
    assert 2 <= len(vertices) <= 2 * (len(data["pos_des"]) - 1)
    assert np.allclose(vertices[0], data["pos_des"][0]) and np.allclose(vertices[-1],
                                                                         data["pos_des"][-1])
    colours = {tuple(np.round(c, 6)) for c in overlay.STATE.colors["trajectory"]}
    assert colours <= {tuple(np.round(speed_rgba(k, SPEED_BINS), 6)) for k in range(SPEED_BINS)}
    blocks = np.asarray(data["blocks"]).reshape(-1, 6)
    margin = float(data["margin"])
    assert held["shells"].shape == (24 * len(blocks), 3) and counts["inflated"] == len(blocks)
    lo, hi = held["shells"][:24].min(axis=0), held["shells"][:24].max(axis=0)
    assert np.allclose(np.r_[lo, hi], np.r_[blocks[0, :3] - margin, blocks[0, 3:] + margin])
    assert overlay.mission() is data and overlay.draws() == 0  # no drawing without a window


def test_preview_over_the_mission_and_its_verdicts(editor):
    path = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 2.0, 1.0], [3.0, 2.0, 2.0]])
    cut = np.array([False, True, False])
    overlay.show_preview(path, cut, trajectory=path[:, :] + 0.1)
    held = overlay.drawn()
    assert np.array_equal(held["preview"], path)
    assert np.array_equal(held["preview_cut"], cut)
    assert np.allclose(held["preview_trajectory"], path + 0.1)
    colours = overlay.STATE.colors["preview"]  # per vertex: two per segment
    assert np.allclose(colours[2:4], overlay.CUT_RGBA) and np.allclose(colours[:2],
                                                                       overlay.PREVIEW_RGBA)
    with pytest.raises(ValueError, match="verdicts"):
        overlay.show_preview(path, cut[:2])
    overlay.clear_preview()
    assert not {"preview", "preview_cut", "preview_trajectory"} & set(overlay.drawn())


def test_a_replan_draws_into_the_overlay_and_makes_no_data_blocks(editor):
    editor.qnav.replan_on_change = True
    replan_after_moving(editor, 0.3)  # the first re-plan: the drone is made
    root = bpy.data.objects[names.DRONE]
    action = root.animation_data.action
    before = census()
    built = replan_after_moving(editor, 0.3)
    after = census()
    assert {k: len(v) for k, v in after.items()} == {k: len(v) for k, v in before.items()}
    assert after == before  # the very same data-blocks, none made, none removed
    mission = built["mission"]
    data = mission.arrays()
    assert np.array_equal(overlay.drawn()["path"], data["waypoints"])
    assert not any(part_objects(part) for part in DRAWN_PARTS)
    # The drone's own objects fly the new flight: its keyframes are the new samples.
    assert bpy.data.objects[names.DRONE] == root and root.animation_data.action == action
    frames, sample = flight_frames(np.asarray(data["t"]), bpy.context.scene.render.fps)
    editor.frame_set(int(frames[-1]))
    assert np.allclose(root.matrix_world.translation, data["pos"][sample[-1]], atol=1e-5)
    assert (editor.frame_start, editor.frame_end) == (int(frames[0]), int(frames[-1]))
    trail = bpy.data.objects[names.TRAIL].data.splines[0]
    assert len(trail.points) == len(sample)
    assert editor.qnav.last_status == "success"


def test_objects_of_an_earlier_drawing_give_way_to_the_overlay(editor):
    work.plan_and_fly(editor, editor.qnav)  # Plan & Fly: objects
    assert part_objects("path") and part_objects("trajectory") and not overlay.drawn()
    drone = bpy.data.objects[names.DRONE]
    editor.qnav.replan_on_change = True
    replan_after_moving(editor, 0.3)
    assert not any(part_objects(part) for part in DRAWN_PARTS)
    assert bpy.data.objects[names.DRONE] == drone  # flown in place, not made again
    assert "path" in overlay.drawn()
    work.plan_and_fly(editor, editor.qnav)  # objects again: the overlay's mission goes
    assert part_objects("path") and "path" not in overlay.drawn()


def test_keep_as_objects_turns_the_overlay_into_objects(editor):
    editor.qnav.replan_on_change = True
    assert not bpy.ops.qnav.keep_objects.poll()  # nothing in the overlay yet
    built = replan_after_moving(editor, 0.3)
    data = built["mission"].arrays()
    corners = len(overlay.drawn()["waypoints"])
    assert bpy.ops.qnav.keep_objects() == {"FINISHED"}
    path = bpy.data.objects["qnav path"]
    points = np.array([p.co[:3] for p in path.data.splines[0].points])
    assert np.allclose(points, data["waypoints"], atol=1e-5)
    assert len([n for n in part_objects("path") if n.startswith("qnav waypoint ")]) == corners
    assert part_objects("trajectory") == ["qnav trajectory"]
    assert part_objects("inflated") == ["qnav inflated"]  # Shells on by default
    assert not part_objects("tree")  # the Tree toggle is off by default: not built
    assert overlay.mission() is None and not overlay.drawn()
    assert not bpy.ops.qnav.keep_objects.poll()


def test_the_show_toggles_hide_overlay_layers(editor):
    overlay.show_mission(work.prepare(editor.qnav).fly().arrays())
    s = editor.qnav
    assert not s.draw_tree  # off by default: held, not drawn
    assert "tree" in overlay.drawn() and "tree" not in overlay.drawn(visible=True)
    s.draw_tree = True
    assert "tree" in overlay.drawn(visible=True)
    s.show_path = False
    visible = overlay.drawn(visible=True)
    assert "path" not in visible and "waypoints" not in visible and "trajectory" in visible
    s.show_trajectory = s.draw_inflated = False
    assert set(overlay.drawn(visible=True)) == {"tree"}


def test_no_gpu_in_background_and_the_handler_follows_registration(editor):
    assert bpy.app.background and overlay.STATE.handle is not None
    overlay.show_preview(np.zeros((2, 3)), np.array([True]))
    overlay.draw_callback()  # what a redraw would run: nothing drawn, nothing failed
    assert overlay.draws() == 0 and overlay.error() == "" and overlay.failures() == 0
    blender_addon.unregister()
    assert overlay.STATE.handle is None and not overlay.drawn()
    blender_addon.register()
    assert overlay.STATE.handle is not None


def test_clear_and_load_map_empty_the_overlay(editor):
    overlay.show_mission(work.prepare(editor.qnav).fly().arrays())
    assert bpy.ops.qnav.clear(discard_edits=True) == {"FINISHED"}
    assert not overlay.drawn() and overlay.mission() is None
    overlay.show_preview(np.zeros((2, 3)), np.array([False]))
    work.load_map(editor, editor.qnav)
    assert not overlay.drawn()


def test_a_failing_draw_is_recorded_and_told_once(editor, monkeypatch, capsys):
    def broken() -> bool:
        raise RuntimeError("no such shader")

    monkeypatch.setattr(overlay, "_draw", broken)
    monkeypatch.setattr(overlay.STATE, "error", "")
    monkeypatch.setattr(overlay.STATE, "failures", 0)
    for _ in range(3):
        overlay.draw_callback()  # never raises into Blender's drawing
    assert "no such shader" in overlay.error() and overlay.failures() == 3
    assert capsys.readouterr().out.count("qnav overlay: drawing failed") == 1
