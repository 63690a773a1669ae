"""Live editing in the bpy module (no window: the tests call what Blender's timer would):
re-planning from the drawn mission (kept, repaired, full, said in the panel), previews that
create no data, the overlay following undo's drawn key. The windowed drags are
test_drag_window.py's. Expected paths are checked against the moved block by dense sampling,
not by the code's own collision test."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from brute import polyline_enters_box  # noqa: E402

import blender_addon  # noqa: E402
from blender_addon import overlay, replan, work  # noqa: E402
from qnav_core.base.resources import maps_dir  # noqa: E402

DATA = ("objects", "meshes", "curves", "materials", "actions", "collections")


@pytest.fixture
def flown():
    """The window map loaded, planned and flown (seeded, by iterations), Re-plan on change on."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender_addon.register()
    scene = bpy.context.scene
    s = scene.qnav
    s.map_path = str(maps_dir() / "window.txt")
    s.use_iterations, s.iterations, s.seed = True, 1500, 3
    work.load_map(scene, s)
    built = work.plan_and_fly(scene, s)
    replan.remember_drawn(scene, built["mission"])
    s.replan_on_change = True
    yield scene, built["mission"]
    blender_addon.unregister()
    bpy.ops.wm.read_factory_settings(use_empty=True)


def counts() -> dict:
    return {kind: len(getattr(bpy.data, kind)) for kind in DATA}


def block(i: int):
    return bpy.data.objects[f"qnav block {i}"]


def edit(scene) -> None:
    """What Blender does after a change: evaluate, then call the depsgraph handler."""
    bpy.context.view_layer.update()
    replan.on_depsgraph_update(scene)


def replanned(scene) -> dict:
    replan.RUNS.pending = False
    replan.start(scene)
    built = replan.finish(scene, timeout=120)
    assert built is not None, scene.qnav.status
    return built


def test_a_far_edit_keeps_the_flight_and_says_so(flown):
    scene, before = flown
    replan.on_depsgraph_update(scene)  # the watched state starts here
    block(3).location.y += 0.5  # the window map's far wall, away from the path
    edit(scene)
    assert replan.RUNS.pending
    built = replanned(scene)
    assert scene.qnav.last_replan.startswith("kept:"), scene.qnav.last_replan
    assert built["mission"].flight is before.flight  # the very same flight, judged again
    assert built["mission"].map.blocks[3][1] == pytest.approx(before.map.blocks[3][1] + 0.5)


def test_a_block_dropped_on_the_path_is_repaired_round_it(flown):
    scene, before = flown
    replan.on_depsgraph_update(scene)
    path = before.plan.waypoints
    k = int(np.argmax(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    middle = (path[k] + path[k + 1]) / 2
    bpy.ops.mesh.primitive_cube_add(size=0.3, location=tuple(middle))
    cube = bpy.context.active_object
    for users in list(cube.users_collection):
        users.objects.unlink(cube)
    bpy.data.collections["qnav map"].objects.link(cube)
    edit(scene)
    built = replanned(scene)
    line = scene.qnav.last_replan
    assert line.startswith(("repaired:", "full:")), line
    new = built["mission"].plan.waypoints
    box = np.r_[middle - 0.15, middle + 0.15]
    margin = built["mission"].report.margin_m
    assert polyline_enters_box(path, box, margin) and not polyline_enters_box(new, box, margin)
    assert built["mission"].status == "success"


def test_a_moved_start_plans_again(flown):
    scene, _ = flown
    scene.qnav.use_map_mission = False
    replan.on_depsgraph_update(scene)
    bpy.data.objects["qnav start"].location.x += 0.3
    edit(scene)
    replanned(scene)
    assert scene.qnav.last_replan.startswith("full:"), scene.qnav.last_replan


def test_previews_create_no_data_and_leave_nothing_once_planned(flown):
    scene, before = flown
    replan.on_depsgraph_update(scene)
    replanned_before = counts()
    block(3).location.y += 0.2
    edit(scene)
    replan.RUNS.preview_started = -1e9
    replan.start_preview(scene)
    assert replan.finish_preview(scene, timeout=30)
    shown = overlay.drawn()
    assert np.array_equal(shown["preview"], before.plan.waypoints)  # kept: the same path
    assert not shown["preview_cut"].any()
    assert counts() == replanned_before  # a preview makes no data-block
    replanned(scene)
    assert "preview" not in overlay.drawn()


def test_a_preview_done_at_once_shows_itself(flown, monkeypatch):
    """A preview whose worker is done before ``start`` returns (a kept path's cut flags take
    under a millisecond) is in the overlay without the timer's next tick: its worker published
    it as the newest preview."""
    from blender_addon.jobs import PreviewRun

    scene, before = flown

    def at_once(run):  # the fastest worker: all of it before the caller goes on
        run._run()
        return run

    monkeypatch.setattr(PreviewRun, "start", at_once)
    replan.on_depsgraph_update(scene)
    block(3).location.y += 0.2
    edit(scene)
    replan.RUNS.preview_started = -1e9
    replan.start_preview(scene)
    assert replan.RUNS.preview.shown
    assert np.array_equal(overlay.drawn()["preview"], before.plan.waypoints)


def test_a_repaired_preview_draws_its_trajectory_and_no_data(flown, monkeypatch):
    """A block dropped on the path while dragging: the preview routes round it and draws the
    new path's trajectory (from its start to its goal, clear of the block), with no
    data-block made."""
    scene, before = flown
    monkeypatch.setattr(replan, "PREVIEW_BUDGET_S", 0.5)  # a repair in time on any machine
    replan.on_depsgraph_update(scene)
    path = before.plan.waypoints
    k = int(np.argmax(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    middle = (path[k] + path[k + 1]) / 2
    cube = block(3)
    cube.location = tuple(middle)
    cube.scale = [s * 0.3 / d for s, d in zip(cube.scale, cube.dimensions)]
    edit(scene)
    assert np.allclose(cube.dimensions, 0.3)
    data = counts()
    replan.RUNS.preview_started = -1e9
    replan.start_preview(scene)
    assert replan.finish_preview(scene, timeout=30)
    shown = overlay.drawn()
    assert not shown["preview_cut"].any()  # repaired
    points = shown["preview_trajectory"]
    np.testing.assert_allclose(points[[0, -1]], shown["preview"][[0, -1]], atol=1e-9)
    box = np.r_[middle - 0.15, middle + 0.15]
    assert polyline_enters_box(path, box, 0.0)
    assert not polyline_enters_box(points, box, 0.0)
    assert counts() == data
    replanned(scene)
    assert "preview_trajectory" not in overlay.drawn()


def test_a_kept_replan_redraws_only_the_moved_shell(flown):
    """Two far edits in a row, both kept: the second leaves the overlay's tree, path and
    trajectory layers as they were (no new version, so no new GPU batch) and moves only the
    shells, which then hold the moved block's inflated box (by hand from the file's numbers)."""
    scene, before = flown
    replan.on_depsgraph_update(scene)
    block(3).location.y += 0.5
    edit(scene)
    replanned(scene)
    versions = dict(overlay.STATE.versions)
    block(3).location.y += 0.25
    edit(scene)
    built = replanned(scene)
    assert scene.qnav.last_replan.startswith("kept:"), scene.qnav.last_replan
    now = overlay.STATE.versions
    assert all(now[layer] == versions[layer]
               for layer in ("tree", "path", "waypoints", "trajectory"))
    assert now["shells"] != versions["shells"]
    margin = built["mission"].report.margin_m
    box = before.map.blocks[3] + [0, 0.75, 0, 0, 0.75, 0]
    grown = np.r_[box[:3] - margin, box[3:] + margin]
    ends = overlay.drawn()["shells"].reshape(-1, 24, 3)[3]
    np.testing.assert_allclose(ends.min(axis=0), grown[:3], atol=1e-5)
    np.testing.assert_allclose(ends.max(axis=0), grown[3:], atol=1e-5)


def test_undo_moves_the_overlay_with_the_drawn_key(flown):
    scene, before = flown
    plan_and_fly_key = scene.qnav.drawn_key
    replan.on_depsgraph_update(scene)
    block(3).location.y += 0.5
    edit(scene)
    replanned(scene)
    drawn_key = scene.qnav.drawn_key
    assert "path" in overlay.drawn()
    scene.qnav.drawn_key = plan_and_fly_key  # as undo does
    replan.on_undo_redo(scene)
    assert "path" not in overlay.drawn()  # Plan & Fly's mission: drawn as objects, not overlay
    scene.qnav.drawn_key = drawn_key  # as redo does
    replan.on_undo_redo(scene)
    assert np.array_equal(overlay.drawn()["path"],
                          replan.RUNS.drawn[drawn_key].mission.arrays()["waypoints"])
