"""Blender as the map editor, in the bpy module: edit the drawn map with ordinary object edits,
save it, plan the scene as edited, re-plan on change, the panel's report, undo. Expected maps
are computed from the file's own numbers by hand (numpy on the parsed file), never by the code
that reads the scene."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import blender_addon  # noqa: E402
from blender_addon import names, replan, scene_map, work  # noqa: E402
from qnav_core.base.resources import maps_dir  # noqa: E402
from qnav_core.mission.results import MissionReport, Status  # noqa: E402
from qnav_core.world.maps import read_map  # noqa: E402

REAL = Path(__file__).resolve().parents[1] / "data" / "real_maps"
ROUND_TRIP_MAPS = [maps_dir() / "window.txt", maps_dir() / "forest.txt", maps_dir() / "city.txt",
                   REAL / "ece276b_monza.txt", REAL / "rotorpy_grid_forest.json",
                   REAL / "own_forest.json", REAL / "own_swapped_corners.json"]


@pytest.fixture
def editor():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender_addon.register()
    yield bpy.context.scene
    blender_addon.unregister()
    bpy.ops.wm.read_factory_settings(use_empty=True)


def load(scene, path: Path):
    scene.qnav.map_path = str(path)
    work.load_map(scene, scene.qnav)
    return read_map(path)


def block(i: int):
    return bpy.data.objects[f"qnav block {i}"]


@pytest.mark.parametrize("path", ROUND_TRIP_MAPS, ids=lambda p: p.name)
@pytest.mark.parametrize("suffix", [".txt", ".json"])
def test_load_then_save_gives_the_same_map(editor, tmp_path, path, suffix):
    original = load(editor, path)
    assert work.unsaved_edits(editor.qnav) == ""
    written, backup = scene_map.save_map(editor.qnav, str(tmp_path / f"saved{suffix}"))
    assert backup is None
    assert read_map(written) == original  # every number exactly, colours to 1e-9


def test_edits_show_exactly(editor, tmp_path):
    original = load(editor, maps_dir() / "forest.txt")
    expected = original.blocks.copy()
    colors = original.colors.copy()
    block(0).location.x += 1.5  # move
    scale = np.array(block(1).scale)
    block(1).scale.z = scale[2] * 2.0  # scale about its centre
    bpy.context.view_layer.update()
    expected[0, [0, 3]] += 1.5
    mid, half = (expected[1, 2] + expected[1, 5]) / 2, (expected[1, 5] - expected[1, 2])
    expected[1, [2, 5]] = mid - half, mid + half
    copy = block(2).copy()  # Shift+D: a linked copy of the object, moved along y
    bpy.data.collections[names.MAP_PART].objects.link(copy)
    copy.location.y -= 2.0
    duplicate = expected[2] - [0, 2.0, 0, 0, 2.0, 0]
    bpy.data.objects.remove(block(3))  # delete
    editor.cursor.location = (4.0, 5.0, 0.75)
    assert bpy.ops.qnav.add_block(size=(1.0, 2.0, 1.5)) == {"FINISHED"}
    bpy.context.view_layer.update()
    added = np.array([3.5, 4.0, 0.0, 4.5, 6.0, 1.5])
    want = np.vstack([expected[:3], duplicate, expected[4:], added])
    want_colors = np.vstack([colors[:3], colors[2], colors[4:], [128.0, 128.0, 128.0]])
    edited = scene_map.scene_map(editor.qnav)
    assert np.allclose(edited.blocks, want, atol=2e-6)
    assert np.allclose(edited.colors, want_colors, atol=0.13)
    # Boxes gone: 0, 1 (moved, scaled) and 3 (deleted); new: 0, 1, the duplicate and the added
    # one. A box gone and one new count as one changed: 3 changed, 1 added.
    assert work.unsaved_edits(editor.qnav) == "3 blocks changed, 1 block added"
    saved, _ = scene_map.save_map(editor.qnav, str(tmp_path / "edited.txt"))
    again = read_map(saved)
    assert np.allclose(again.blocks, want, atol=2e-6) and again.boundary.tolist() == \
        original.boundary.tolist()
    assert work.unsaved_edits(editor.qnav) == ""  # the scene is its new file now
    # The boundary is an editable box too.
    bpy.data.objects[names.BOUNDARY].scale.z *= 2
    bpy.context.view_layer.update()
    b = original.boundary
    assert scene_map.scene_map(editor.qnav).boundary[5] == pytest.approx(
        b[5] + (b[5] - b[2]) / 2, abs=1e-5)


def test_a_map_file_changed_by_another_program_is_compared_anew(editor, tmp_path):
    """The scene is compared with its file as the file is now: a file rewritten behind
    Blender's back (another editor, a git checkout) counts, however often it was read before."""
    path = tmp_path / "room.txt"
    path.write_text("boundary 0 0 0 10 10 5\nblock 4 4 0 6 6 5 255 0 0\n")
    load(editor, path)
    for _ in range(2):
        assert work.unsaved_edits(editor.qnav) == ""
    path.write_text("boundary 0 0 0 10 10 5\nblock 4 4 0 6 6 4 255 0 0\n")  # same size
    assert work.unsaved_edits(editor.qnav) == "1 block changed"
    path.write_text("boundary 0 0 0 10 10 5\nblock 4 4 0 6 6 5 255 0 0\nblock 1 1 0 2 2 1\n")
    assert work.unsaved_edits(editor.qnav) == "1 block deleted"


def test_a_turned_block_is_refused_by_name_and_a_quarter_turn_is_a_box(editor, tmp_path):
    original = load(editor, maps_dir() / "window.txt")
    block(1).rotation_euler.z = math.radians(90)
    bpy.context.view_layer.update()
    lo, hi = original.blocks[1, :3], original.blocks[1, 3:]
    c, h = (lo + hi) / 2, (hi - lo) / 2
    turned = np.r_[c - h[[1, 0, 2]], c + h[[1, 0, 2]]]
    assert np.allclose(scene_map.scene_map(editor.qnav).blocks[1], turned, atol=1e-5)
    block(1).rotation_euler.z = math.radians(30)
    bpy.context.view_layer.update()
    target = tmp_path / "out.txt"
    with pytest.raises(scene_map.SceneMapError, match=r"qnav block 1: rotated by about 30.0"):
        scene_map.save_map(editor.qnav, str(target))
    assert not target.exists()
    with pytest.raises(RuntimeError, match="qnav block 1: rotated"):
        bpy.ops.qnav.save_map(filepath=str(target))
    with pytest.raises(work.AddonError, match="qnav block 1: rotated"):
        work.plan_and_fly(editor, editor.qnav)


def test_save_keeps_the_file_it_replaces_and_refuses_links(editor, tmp_path):
    load(editor, maps_dir() / "window.txt")
    mine = tmp_path / "mine.txt"
    mine.write_text("# my own notes\n")
    block(0).location.z += 0.5
    bpy.context.view_layer.update()
    assert bpy.ops.qnav.save_map(filepath=str(mine)) == {"FINISHED"}
    assert (tmp_path / "mine.txt.bak").read_text() == "# my own notes\n"
    assert read_map(mine).blocks[0, 2] == pytest.approx(read_map(maps_dir() / "window.txt")
                                                        .blocks[0, 2] + 0.5, abs=1e-6)
    assert editor.qnav.map_path == str(mine)
    link = tmp_path / "link.txt"
    os.symlink(mine, link)
    with pytest.raises(scene_map.SceneMapError, match="is a symbolic link: refusing to write through it"):
        scene_map.save_map(editor.qnav, str(link))


def test_bundled_maps_are_not_overwritten(editor, tmp_path):
    load(editor, maps_dir() / "window.txt")
    bundled = maps_dir() / "window.txt"
    before = bundled.read_bytes()
    with pytest.raises(scene_map.SceneMapError, match="bundled maps"):
        scene_map.save_map(editor.qnav, str(bundled))
    assert bundled.read_bytes() == before and not bundled.with_name("window.txt.bak").exists()
    suggested = Path(scene_map.suggested_path(str(bundled)))
    assert suggested.name == "window_edited.txt" and suggested.parent != bundled.parent
    mine = tmp_path / "mine.json"
    assert scene_map.suggested_path(str(mine)) == str(mine)


def test_plan_and_fly_plans_the_scene_as_edited(editor):
    original = load(editor, maps_dir() / "window.txt")
    moved = block(0)
    moved.location.x += 0.4
    bpy.context.view_layer.update()
    before = {o.name: tuple(o.matrix_world.translation) for o in bpy.data.objects
              if o.name.startswith("qnav block")}
    built = work.plan_and_fly(editor, editor.qnav)
    mission = built["mission"]
    expected = original.blocks.copy()
    expected[0, [0, 3]] += 0.4
    assert np.allclose(mission.map.blocks, expected, atol=1e-6)  # the scene's map, not the file
    assert any("planned the scene as edited" in note for note in mission.report.notes)
    after = {o.name: tuple(o.matrix_world.translation) for o in bpy.data.objects
             if o.name.startswith("qnav block")}
    assert after == before  # the edited blocks are the user's: not redrawn from the file
    shells = bpy.data.objects["qnav inflated"].data
    corners = np.array([v.co[:] for v in shells.vertices]).reshape(-1, 8, 3)
    grown = np.c_[expected[:, :3] - mission.report.margin_m, expected[:, 3:] + mission.report.margin_m]
    assert np.allclose(np.c_[corners.min(1), corners.max(1)], grown, atol=1e-5)
    # The panel's report.
    s = editor.qnav
    assert s.last_status == "success" and math.isnan(s.last_collision_time)
    assert s.last_scene_note == ("planned the scene as edited: 1 block changed unlike "
                                 "window.txt (Save Map keeps the edits)")
    assert s.last_path_length == pytest.approx(mission.report.path_length_m, rel=1e-6)
    assert s.last_flight_time == pytest.approx(mission.report.flight_time_s, rel=1e-6)
    assert s.last_tracking_rms == pytest.approx(mission.report.tracking_rms_m, rel=1e-5)
    assert s.last_min_clearance == pytest.approx(mission.report.min_clearance_m, rel=1e-5)


def test_load_map_and_clear_ask_before_discarding_edits(editor):
    load(editor, maps_dir() / "window.txt")
    block(2).location.y += 1.0
    bpy.context.view_layer.update()
    for op in (bpy.ops.qnav.load_map, bpy.ops.qnav.clear):
        with pytest.raises(RuntimeError, match="edits not in its file"):
            op()
        assert block(2).location.y == pytest.approx(
            read_map(maps_dir() / "window.txt").blocks[2, [1, 4]].mean() + 1.0, abs=1e-6)
    assert bpy.ops.qnav.load_map(discard_edits=True) == {"FINISHED"}
    assert work.unsaved_edits(editor.qnav) == ""


def test_replan_on_change_runs_the_latest_edit_only(editor):
    original = load(editor, maps_dir() / "window.txt")
    editor.qnav.replan_on_change = True
    assert replan.watching(editor)
    replan.on_depsgraph_update(editor)
    assert replan.RUNS.changed_at is None  # nothing moved yet
    block(0).location.x += 0.3
    bpy.context.view_layer.update()
    replan.on_depsgraph_update(editor)
    assert replan.RUNS.changed_at is not None  # the timer would start the run when quiet
    replan.start(editor)
    first = replan.RUNS.run
    block(0).location.x += 0.3  # moved again before the first run ended
    bpy.context.view_layer.update()
    replan.start(editor)
    built = replan.finish(editor, timeout=120)
    assert built is not None
    assert first.cancelled and (first.stopped or first.mission is not None)  # never drawn
    expected = original.blocks[0].copy()
    expected[[0, 3]] += 0.6
    assert np.allclose(built["mission"].map.blocks[0], expected, atol=1e-6)
    assert "qnav drone" in bpy.data.objects and editor.qnav.last_status == "success"


def test_jump_to_collision(editor):
    load(editor, maps_dir() / "window.txt")
    s = editor.qnav
    with pytest.raises(RuntimeError):  # no collision: the button's poll refuses
        bpy.ops.qnav.jump_to_collision()
    editor.frame_start, editor.frame_end, editor.render.fps = 1, 900, 30
    work.record_report(s, MissionReport(status=Status.COLLISION, first_collision_s=4.5,
                                        path_length_m=12.0, min_clearance_m=-0.01))
    assert s.last_status == "collision" and s.last_min_clearance == pytest.approx(-0.01)
    assert bpy.ops.qnav.jump_to_collision() == {"FINISHED"}
    assert editor.frame_current == 1 + 135


def snapshot() -> dict:
    """The scene as a user sees it: every object's name, location and scale (animated ones by
    name only: their values follow the frame), and the panel's report."""
    def pose(o):
        if o.animation_data is not None and o.animation_data.action is not None:
            return "animated"
        return tuple(round(v, 6) for v in o.location), tuple(round(v, 6) for v in o.scale)

    return {"objects": {o.name: pose(o) for o in bpy.context.scene.objects},
            "report": bpy.context.scene.qnav.last_status, "frame": bpy.context.scene.frame_current}


def changes(a: dict, b: dict) -> dict:
    """What differs between two snapshots (empty: the same scene)."""
    objects = {k: (a["objects"].get(k), b["objects"].get(k))
               for k in set(a["objects"]) | set(b["objects"]) if a["objects"].get(k) != b["objects"].get(k)}
    others = {k: (a[k], b[k]) for k in ("report", "frame") if a[k] != b[k]}
    return {**objects, **others}


def test_every_operator_is_undone_to_a_consistent_scene(editor, tmp_path):
    """Each qnav operator is UNDO (so Blender stores a step when a user runs it; from a script
    the bpy module stores steps only when told, so the test pushes them as the UI would), and
    undoing it gives back the scene before, redoing the scene after, each still a map."""
    from blender_addon.ops import CLASSES as ALL
    from blender_addon.ops import QNAV_OT_cancel, QNAV_OT_frame_map, QNAV_OT_play_flight

    # Cancel stops a run, Frame Map moves the views, Play Flight the playhead: no data changes.
    NO_DATA = (QNAV_OT_cancel, QNAV_OT_frame_map, QNAV_OT_play_flight)
    assert not any("UNDO" in cls.bl_options for cls in NO_DATA)
    CLASSES = [cls for cls in ALL if cls not in NO_DATA]
    assert all("UNDO" in cls.bl_options for cls in CLASSES)
    editor.qnav.map_path = str(maps_dir() / "window.txt")
    def collided() -> None:  # the report of a mission that hit something 4.5 s in
        work.record_report(bpy.context.scene.qnav, MissionReport(
            status=Status.COLLISION, first_collision_s=4.5))

    def replanned() -> None:  # a re-plan's drawing: the mission in the overlay
        s = bpy.context.scene.qnav
        work.draw(bpy.context.scene, s, work.prepare(s).fly(), as_overlay=True)

    steps = [("load map", None, lambda: bpy.ops.qnav.load_map()),
             ("add block", None, lambda: bpy.ops.qnav.add_block()),
             ("plan & fly", None, lambda: bpy.ops.qnav.plan_fly()),
             ("keep objects", replanned, lambda: bpy.ops.qnav.keep_objects()),
             ("add drone", None, lambda: bpy.ops.qnav.add_drone()),  # after: one drone flies
             ("jump to collision", collided, lambda: bpy.ops.qnav.jump_to_collision()),
             ("save map", None, lambda: bpy.ops.qnav.save_map(filepath=str(tmp_path / "m.txt"))),
             ("clear", None, lambda: bpy.ops.qnav.clear())]
    assert {f"qnav.{name.replace(' & ', '_').replace(' ', '_')}" for name, _, _ in steps} == {
        cls.bl_idname for cls in CLASSES}  # every operator
    for name, setup, run in steps:
        if setup is not None:
            setup()
        bpy.ops.ed.undo_push(message=f"before {name}")
        before = snapshot()
        assert run() == {"FINISHED"}, name
        bpy.ops.ed.undo_push(message=name)
        changed = snapshot()
        assert changed != before or name == "save map", name
        bpy.ops.ed.undo()
        assert not changes(snapshot(), before), name
        if scene_map.has_scene_map():  # the scene undone to still reads as a map
            scene_map.scene_map(bpy.context.scene.qnav)
        bpy.ops.ed.redo()
        assert not changes(snapshot(), changed), name


def test_a_cube_added_by_hand_counts_with_its_object_colour(editor):
    """Shift+A > Cube (2 m, no material) put in the map's collection is a block."""
    original = load(editor, maps_dir() / "window.txt")
    bpy.ops.mesh.primitive_cube_add(size=2.0, location=(2.0, 7.0, 1.5))
    cube = bpy.context.active_object
    for owner in list(cube.users_collection):
        owner.objects.unlink(cube)
    bpy.data.collections[names.MAP_PART].objects.link(cube)
    cube.scale = (0.5, 1.0, 1.5)
    cube.color = (1.0, 0.5, 0.0, 1.0)
    bpy.context.view_layer.update()
    edited = scene_map.scene_map(editor.qnav)
    assert len(edited.blocks) == len(original.blocks) + 1
    assert np.allclose(edited.blocks[-1], [1.5, 6.0, 0.0, 2.5, 8.0, 3.0], atol=1e-6)
    assert np.allclose(edited.colors[-1], [255.0, 127.5, 0.0], atol=0.01)


def test_other_objects_in_the_map_collection_leave_every_block_its_own_box_and_colour(editor):
    """An empty and a curve among the blocks (the map's collection lists them between), a block
    recoloured through its material and one given a quarter turn: each block is read as the
    file says, against the numbers parsed from the file (the blocks are read all at once)."""
    original = load(editor, maps_dir() / "forest.txt")
    part = bpy.data.collections[names.MAP_PART]
    part.objects.link(bpy.data.objects.new("a helper empty", None))
    curve = bpy.data.curves.new("a note", "CURVE")
    part.objects.link(bpy.data.objects.new("a note", curve))
    for i in (2, 5):  # relinked: now listed after the empty and the curve
        part.objects.unlink(block(i))
        part.objects.link(block(i))
    material = block(4).material_slots[0].material.copy()
    material.diffuse_color = (0.2, 0.4, 0.6, 1.0)
    block(4).material_slots[0].link = "OBJECT"  # this block's own (blocks share meshes)
    block(4).material_slots[0].material = material
    turned = block(6)
    centre = (original.blocks[6, :3] + original.blocks[6, 3:]) / 2
    turned.rotation_euler.z += math.pi / 2  # about its origin, the box's centre
    bpy.context.view_layer.update()
    edited = scene_map.scene_map(editor.qnav)
    half = (original.blocks[6, 3:] - original.blocks[6, :3]) / 2
    want = original.blocks.copy()
    want[6] = np.r_[centre - half[[1, 0, 2]], centre + half[[1, 0, 2]]]
    assert np.allclose(edited.blocks, want, atol=2e-6)
    want_colors = original.colors.copy()
    want_colors[4] = [51.0, 102.0, 153.0]
    assert np.allclose(edited.colors, want_colors, atol=1e-3)
    assert np.array_equal(edited.colors[:4], original.colors[:4])  # the file's own numbers


class FakeLayout:
    """Records what a panel draws (labels and operators), as Blender's UILayout would show."""

    def __init__(self, log):
        self.log = log
        self.active = True

    def __getattr__(self, name):
        if name in ("row", "column", "box", "grid_flow", "split"):
            return lambda *a, **k: FakeLayout(self.log)
        return lambda *a, **k: self.log.append((name, a, k))


def draw_panels(log) -> None:
    """Every qnav panel, as the sidebar draws them (the Report panel only when it polls)."""
    from blender_addon.panels import CLASSES

    for cls in CLASSES:
        if not hasattr(cls, "poll") or cls.poll(bpy.context):
            cls.draw(type("P", (), {"layout": FakeLayout(log)})(), bpy.context)


def test_the_panel_shows_the_last_report_and_the_collision_button(editor):
    load(editor, maps_dir() / "window.txt")
    work.record_report(editor.qnav, MissionReport(
        status=Status.COLLISION, first_collision_s=4.5, path_length_m=12.345, flight_time_s=6.0,
        tracking_rms_m=0.0123, min_clearance_m=-0.01))
    log: list = []
    draw_panels(log)
    labels = [k.get("text", a[0] if a else "") for name, a, k in log if name == "label"]
    assert "Last mission: collision" in labels
    # Rounded as the status line rounds (seconds to 0.01, RMS to 0.1 cm, clearance to 1 mm).
    assert {"Path length: 12.35 m", "Flight time: 6.00 s", "Tracking RMS: 1.2 cm",
            "Min clearance: -0.010 m"} <= set(labels)
    ops = [a[0] for name, a, k in log if name == "operator"]
    assert "qnav.jump_to_collision" in ops and "qnav.save_map" in ops and "qnav.add_block" in ops
    work.record_report(editor.qnav, MissionReport(status=Status.NO_PATH))
    log.clear()
    draw_panels(log)
    labels = [k.get("text", a[0] if a else "") for name, a, k in log if name == "label"]
    assert {"Path length: - (no path found)", "Min clearance: - (no path found)"} <= set(labels)
    assert "qnav.jump_to_collision" not in [a[0] for name, a, k in log if name == "operator"]


def test_a_map_without_start_and_goal_lines(editor, tmp_path):
    """A course map whose start and goal live elsewhere (its authors' code): the panel says how
    to give them; given, the spheres appear and are saved with the edits, as is the margin."""
    room = REAL / "ece276b_room.txt"
    original = load(editor, room)
    assert original.start is None and "qnav start" not in bpy.data.objects
    with pytest.raises(work.AddonError, match=r"ece276b_room.txt as edited\): no start and no "
                                              r"goal line: untick \"Map's start and goal\""):
        work.plan_and_fly(editor, editor.qnav)
    s = editor.qnav
    s.use_map_mission = False
    s.start, s.goal = (1.0, 5.0, 1.5), (9.0, 7.0, 1.5)  # starter_code/utils.py test_room()
    s.use_margin, s.margin = True, 0.3
    built = work.plan_and_fly(editor, s)
    assert built["report"].status == "success"
    assert tuple(bpy.data.objects["qnav goal"].location) == pytest.approx((9.0, 7.0, 1.5))
    assert work.unsaved_edits(s) == "the start, the goal, the margin"
    saved = read_map(scene_map.save_map(s, str(tmp_path / "room.txt"))[0])
    assert saved.start.tolist() == [1.0, 5.0, 1.5] and saved.goal.tolist() == [9.0, 7.0, 1.5]
    assert saved.margin == 0.3 and np.array_equal(saved.blocks, original.blocks)


def test_save_never_overwrites_a_backup_and_refuses_what_is_not_a_regular_file(editor, tmp_path):
    import stat

    load(editor, maps_dir() / "window.txt")
    mine = tmp_path / "mine.txt"
    mine.write_text("# version 1\n")
    (tmp_path / "mine.txt.bak").write_text("# the user's own backup\n")
    written, backup = scene_map.save_map(editor.qnav, str(mine))
    assert backup == tmp_path / "mine.txt.1.bak" and backup.read_text() == "# version 1\n"
    assert (tmp_path / "mine.txt.bak").read_text() == "# the user's own backup\n"
    second = mine.read_text()
    _, backup = scene_map.save_map(editor.qnav, str(mine))
    assert backup == tmp_path / "mine.txt.2.bak" and backup.read_text() == second
    assert (tmp_path / "mine.txt.1.bak").read_text() == "# version 1\n"
    device = tmp_path / "device.txt"
    try:
        os.mknod(device, stat.S_IFCHR | 0o666, os.makedev(1, 3))  # /dev/null's numbers
    except OSError as err:
        pytest.skip(f"cannot make a device node here: {err}")
    with pytest.raises(scene_map.SceneMapError, match="character device, not a regular file"):
        scene_map.save_map(editor.qnav, str(device))
    assert stat.S_ISCHR(os.lstat(device).st_mode) and not (tmp_path / "device.txt.bak").exists()
    fifo = tmp_path / "fifo.txt"
    os.mkfifo(fifo)  # reading it for a backup would wait for a writer for ever
    with pytest.raises(scene_map.SceneMapError, match="FIFO, not a regular file"):
        scene_map.save_map(editor.qnav, str(fifo))
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
