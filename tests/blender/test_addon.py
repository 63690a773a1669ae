"""The add-on with the bpy module: registration, the work functions and the scene they build."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

bpy = pytest.importorskip("bpy")

import blender_addon  # noqa: E402
from blender_addon import draw as builders  # noqa: E402
from blender_addon import work  # noqa: E402
from blender_addon.jobs import FlightJob, FlightRun  # noqa: E402
from qnav_core.base.resources import default_map_path, maps_dir  # noqa: E402


def test_register_unregister_ten_times(fresh_scene):
    for _ in range(10):
        blender_addon.register()
        assert hasattr(bpy.types.Scene, "qnav")
        assert hasattr(bpy.types, "VIEW3D_PT_qnav")
        assert hasattr(bpy.ops.qnav, "plan_fly") and hasattr(bpy.ops.qnav, "clear")
        blender_addon.unregister()
        assert not hasattr(bpy.types.Scene, "qnav")
        assert not hasattr(bpy.types, "VIEW3D_PT_qnav")


def test_plan_and_fly_builds_the_mission(registered):
    scene = registered
    settings = scene.qnav
    settings.map_path = str(maps_dir() / "window.txt")
    settings.draw_tree = True  # off by default (issue 29): here the tree's drawing is checked
    user_objects = {o.name for o in bpy.data.objects}
    built = work.plan_and_fly(scene, settings)
    report = built["report"]
    blocks = [o for o in bpy.data.objects if o.name.startswith("qnav block ")]
    assert len(blocks) == 4  # one cube per block of the window map
    # The shells: one object whose boxes are the map's blocks grown by the judged margin.
    from qnav_core.world.maps import read_map

    m = read_map(settings.map_path)
    shells = bpy.data.objects["qnav inflated"].data
    corners = np.array([v.co[:] for v in shells.vertices]).reshape(-1, 8, 3)
    grown = np.c_[m.blocks[:, :3] - report.margin_m, m.blocks[:, 3:] + report.margin_m]
    assert np.allclose(np.c_[corners.min(1), corners.max(1)], grown, atol=1e-5)
    assert len(shells.polygons) == 6 * len(m.blocks)
    tree = bpy.data.objects["qnav tree"]
    plan = built["mission"].plan
    # A curve (loose mesh edges would not render): every drawn point is a node, and every edge
    # of the planner's tree lies on a drawn segment (collinear nodes of a chain are not drawn).
    assert built["tree_edges"] == int((plan.tree_parents >= 0).sum()) > 100
    splines = [np.array([tuple(p.co)[:3] for p in spline.points]) for spline in tree.data.splines]
    drawn = np.concatenate(splines)
    child = np.flatnonzero(plan.tree_parents >= 0)
    assert cKDTree(plan.tree_nodes).query(drawn)[0].max() < 1e-5
    a = np.concatenate([s[:-1] for s in splines])
    d = np.concatenate([s[1:] for s in splines]) - a
    ends = np.concatenate([plan.tree_nodes[child], plan.tree_nodes[plan.tree_parents[child]],
                           (plan.tree_nodes[child] + plan.tree_nodes[plan.tree_parents[child]]) / 2])
    for chunk in np.array_split(ends, max(1, len(ends) // 200)):  # brute force, in chunks
        t = np.clip(np.einsum("psk,sk->ps", chunk[:, None] - a[None], d) / (d * d).sum(1), 0, 1)
        gap = np.linalg.norm(chunk[:, None] - (a[None] + t[..., None] * d[None]), axis=2).min(1)
        assert gap.max() < 1e-5  # each edge's ends and midpoint are on the drawn tree
    # The drone's animation matches the flown states at sampled frames.
    drone = bpy.data.objects["qnav drone"]
    fps = scene.render.fps
    assert scene.frame_end == pytest.approx(1 + report.flight_time_s * fps, abs=fps * 2)
    flight = built["mission"].flight
    for frame in (1, scene.frame_end // 3, scene.frame_end // 2, scene.frame_end):
        scene.frame_set(frame)
        k = min(np.searchsorted(flight.t, (frame - 1) / fps), len(flight.t) - 1)
        assert np.allclose(np.array(drone.matrix_world.translation), flight.pos[k], atol=1e-4)
        q = np.array(drone.matrix_world.to_quaternion())
        assert min(np.abs(q - flight.quat[k]).max(), np.abs(q + flight.quat[k]).max()) < 1e-3
    scene.frame_set(scene.frame_end)
    goal = np.array(report.goal)
    assert np.linalg.norm(np.array(drone.matrix_world.translation) - goal) < 0.06
    # Twice: the same objects; the user's own objects are untouched.
    count = len(bpy.data.objects)
    work.plan_and_fly(scene, settings)
    assert len(bpy.data.objects) == count
    assert user_objects <= {o.name for o in bpy.data.objects}
    # Clear: only the user's objects remain, and no qnav data-block is left behind.
    bpy.ops.qnav.clear()
    assert {o.name for o in bpy.data.objects} == user_objects
    for kind in ("meshes", "curves", "materials", "actions", "cameras", "lights", "worlds",
                 "collections"):
        assert not [b for b in getattr(bpy.data, kind) if b.get(builders.TAG)], kind


def test_drone_keyframes_follow_the_flight(fresh_scene):
    t = np.linspace(0, 2, 1001)
    pos = np.c_[t, 2 * t, np.ones_like(t)]
    quat = np.tile([1.0, 0, 0, 0], (len(t), 1))
    data = {"boundary": np.array([0, 0, 0, 10, 10, 3.0]), "blocks": np.zeros((0, 6)),
            "margin": np.array(0.25), "t": t, "pos": pos, "quat": quat}
    builders.clear(fresh_scene)
    drone = builders.build_drone(fresh_scene, data, fps=30)
    for frame in (1, 16, 31, 61):
        fresh_scene.frame_set(frame)
        expected = pos[min(np.searchsorted(t, (frame - 1) / 30), len(t) - 1)]
        assert np.allclose(np.array(drone.matrix_world.translation), expected, atol=1e-3)


def test_malformed_map_is_reported_and_changes_nothing(registered, tmp_path):
    scene = registered
    bad = tmp_path / "bad.txt"
    bad.write_text("boundary 0 0 0 1 1 1\nblok 0 0 0 1 1 1\n")
    scene.qnav.map_path = str(bad)
    before = {o.name for o in bpy.data.objects}
    with pytest.raises(work.AddonError, match="bad.txt:2: unknown keyword 'blok'"):
        work.plan_and_fly(scene, scene.qnav)
    # The operator reports the same one line as an error (from a script, Blender raises it).
    with pytest.raises(RuntimeError, match="bad.txt:2: unknown keyword 'blok'"):
        bpy.ops.qnav.load_map()
    assert {o.name for o in bpy.data.objects} == before


def test_dragged_markers_are_read_back(registered):
    scene = registered
    settings = scene.qnav
    settings.map_path = str(maps_dir() / "window.txt")
    settings.use_map_mission = False
    settings.start, settings.goal = (1.0, 2.0, 1.0), (9.0, 2.0, 1.0)
    work.load_map(scene, settings)
    start = bpy.data.objects["qnav start"]
    assert tuple(start.location) == pytest.approx((1.0, 2.0, 1.0))
    start.location = (1.5, 3.0, 2.0)  # the user drags the red sphere
    built = work.plan_and_fly(scene, settings)
    assert tuple(settings.start) == pytest.approx((1.5, 3.0, 2.0))
    assert built["report"].start == pytest.approx([1.5, 3.0, 2.0])
    assert tuple(bpy.data.objects["qnav start"].location) == pytest.approx((1.5, 3.0, 2.0))


def test_plan_fly_operator_headless(registered):
    scene = registered
    scene.qnav.map_path = str(maps_dir() / "window.txt")
    assert bpy.ops.qnav.plan_fly() == {"FINISHED"}
    assert "qnav drone" in bpy.data.objects
    assert bpy.ops.qnav.clear() == {"FINISHED"}
    assert "qnav drone" not in bpy.data.objects


def test_a_flight_run_ends_in_its_mission_its_cancel_or_its_error(registered):
    """What Plan & Fly and re-plan read from a worker: progress, then exactly one outcome."""
    settings = registered.qnav
    assert settings.map_path == str(default_map_path())  # the bundled maps, found by resources
    settings.map_path = str(maps_dir() / "window.txt")
    job = work.prepare(settings)
    assert isinstance(job, FlightJob) and job.source == settings.map_path and job.note == ""
    flown = FlightRun(job).start()
    assert flown.wait(120)
    assert flown.mission is not None and flown.mission.status == "success"
    assert not flown.stopped and flown.error is None and not flown.cancelled
    assert 0.0 < flown.fraction <= 1.0 and flown.text.startswith("flight: ")
    cancelled = FlightRun(job)
    cancelled.cancel()  # before its first progress report: it stops there
    assert cancelled.start().wait(120)
    assert cancelled.stopped and cancelled.mission is None and cancelled.error is None
    broken = FlightRun(FlightJob(42, job.options)).start()  # not a map: a bug, not a report
    assert broken.wait(120)
    # One line naming the bug's type (Python 3.11 and 3.13 word the message differently).
    assert broken.error.startswith("TypeError: ") and "int" in broken.error
    assert "\n" not in broken.error
    assert broken.mission is None and not broken.stopped


class GatedJob:
    """A real job whose worker, after the mission's last progress report, waits for the test:
    so the test sees the run under way at least once, and its last report, whatever the
    machine's speed."""

    def __init__(self, job: FlightJob) -> None:
        import threading

        self.job, self.done, self.go = job, threading.Event(), threading.Event()

    incremental = False  # flies from nothing, as Plan & Fly does

    def fly(self, progress=None):
        mission = self.job.fly(progress)
        self.done.set()
        self.go.wait(120)
        return mission


def test_a_run_under_way_shows_consistent_progress_then_clears(registered):
    """What the panel reads while Plan & Fly's timer polls its run (``ops.poll_run`` is the timer's
    tick): running, a fraction in [0, 1] that never decreases over the stages, a stage text
    whose "X of Y" has X <= Y; nothing under way once it has ended."""
    import re

    from blender_addon import ops

    settings = registered.qnav
    settings.map_path = str(maps_dir() / "window.txt")
    gated = GatedJob(work.prepare(settings))
    run = FlightRun(gated).start()
    ops.RUNNING[0] = run  # as Plan & Fly's execute does
    seen, quiet = [], None
    try:
        while ops.poll_run(bpy.context, run):
            assert ops.running() is run
            seen.append((run.fraction, run.text, settings.status))
            if gated.done.is_set() and not gated.go.is_set():
                # The worker waits at the gate and its text stands still: one more tick, and the
                # status line must be that text exactly (while it flies, the worker may move on
                # between the tick's copy and this test's reading).
                assert ops.poll_run(bpy.context, run)
                quiet = (run.text, settings.status)
                gated.go.set()
            run.wait(0.05)
    finally:
        gated.go.set()
    assert seen and ops.running() is None and ops.RUNNING[0] is None
    assert run.mission is not None and run.mission.status == "success"
    fractions = [f for f, _, _ in seen]
    assert all(0.0 <= f <= 1.0 for f in fractions)
    assert all(b >= a for a, b in zip(fractions, fractions[1:]))
    assert seen[-1][1].startswith("flight: ")  # the worker's last report was seen
    assert quiet is not None and quiet[0] == quiet[1]  # the status line follows the run
    for _, text, status in seen:
        assert status.split(":")[0] in {"", *(t.split(":")[0] for _, t, _ in seen)}
        for line in (text, status):
            for done, total in re.findall(r"(\d+(?:\.\d+)?) of (\d+(?:\.\d+)?)", line):
                assert float(done) <= float(total), line


def view_regions() -> list:
    """Every 3D view's region_3d on the window's screen (the bpy module has the factory one)."""
    return [area.spaces.active.region_3d for window in bpy.context.window_manager.windows
            for area in window.screen.areas if area.type == "VIEW_3D"]


def test_load_map_frames_every_3d_view_on_the_map(registered):
    from qnav_core.world.maps import read_map

    scene = registered
    scene.qnav.map_path = str(maps_dir() / "window.txt")
    regions = view_regions()
    assert regions  # the factory startup's Layout screen has a 3D view
    for view in regions:  # somewhere else: the startup view's centre is the world's origin
        view.view_location, view.view_distance = (-40.0, 25.0, 3.0), 0.5
    assert not bpy.ops.qnav.frame_map.poll()  # no map yet
    work.load_map(scene, scene.qnav)
    b = read_map(scene.qnav.map_path).boundary
    centre, half_diagonal = (b[:3] + b[3:]) / 2, float(np.linalg.norm(b[3:] - b[:3])) / 2
    for view in regions:
        assert tuple(view.view_location) == pytest.approx(tuple(centre), abs=1e-3)
        assert view.view_distance >= half_diagonal
    assert bpy.ops.qnav.frame_map.poll()
    regions[0].view_location = (9.0, 9.0, 9.0)
    assert bpy.ops.qnav.frame_map() == {"FINISHED"}
    assert tuple(regions[0].view_location) == pytest.approx(tuple(centre), abs=1e-3)


def test_a_repeated_plan_and_fly_frames_as_a_fresh_fit_does(registered):
    """A second Plan & Fly takes the first one's camera fit (``FITS``), and its answer is what
    Blender's own fit gives on the final scene; another resolution fits again."""
    from blender_addon import names
    from blender_addon.draw.cameras import _content_top
    from qnav_core.scene.drawing import framing_corners
    from qnav_core.world.maps import read_map

    scene, settings = registered, registered.qnav
    settings.map_path = str(maps_dir() / "window.txt")
    settings.use_iterations, settings.iterations = True, 300
    boundary = read_map(settings.map_path).boundary

    def fresh_fit(view: str):
        coords = framing_corners(boundary, _content_top()).ravel().tolist()
        obj = bpy.data.objects[names.camera(view)]
        return obj.camera_fit_coords(bpy.context.evaluated_depsgraph_get(), coords)

    for resolution in (960, 960, 1280):
        scene.render.resolution_x = resolution
        work.plan_and_fly(scene, settings)
        for view in ("oblique", "top"):
            obj = bpy.data.objects[names.camera(view)]
            location, ortho_scale = fresh_fit(view)
            if obj.data.type == "ORTHO":
                assert obj.data.ortho_scale == pytest.approx(ortho_scale, rel=1e-6)
                assert tuple(obj.location[:2]) == pytest.approx(tuple(location[:2]), abs=1e-5)
            else:
                assert tuple(obj.location) == pytest.approx(tuple(location), abs=1e-5)


def test_the_cameras_frame_the_top_of_everything_drawn(registered):
    """The content's top that the cameras frame (every collection's boxes read at once) is the
    highest corner of every drawn mesh and curve but the boundary, by mathutils corner by
    corner, with a block raised above the rest."""
    from mathutils import Vector

    from blender_addon import names
    from blender_addon.draw.cameras import _content_top

    scene, settings = registered, registered.qnav
    settings.map_path = str(maps_dir() / "forest.txt")
    settings.use_iterations, settings.iterations = True, 300
    work.plan_and_fly(scene, settings)
    bpy.data.objects["qnav block 3"].location.z += 7.5
    bpy.context.view_layer.update()
    tops = [(obj.matrix_world @ Vector(corner)).z for obj in bpy.data.objects
            if obj.type in {"MESH", "CURVE"} and not obj.name.startswith(names.BOUNDARY)
            and obj.name in bpy.data.collections[builders.COLLECTION].all_objects
            and not obj.name.startswith("qnav camera") for corner in obj.bound_box]
    assert _content_top() == pytest.approx(max(tops), abs=1e-5)
    assert _content_top() > 8.0  # the raised block's top, above the 5 m boundary


def test_plan_and_fly_keeps_qnav_cameras_and_fits_the_timeline(registered):
    """A user looking through qnav's top camera stays in it after another Plan & Fly (on
    another map: the same objects, moved); the first mission drawn frames the views; the
    scene's frames are the flight's."""
    from blender_addon import names
    from qnav_core.scene.drawing import FPS, flight_frames
    from qnav_core.world.maps import read_map

    scene = registered
    settings = scene.qnav
    settings.map_path = str(maps_dir() / "window.txt")
    assert not bpy.ops.qnav.play_flight.poll()
    work.plan_and_fly(scene, settings)
    b = read_map(settings.map_path).boundary
    for view in view_regions():  # drawn for the first time: framed
        assert tuple(view.view_location) == pytest.approx(tuple((b[:3] + b[3:]) / 2), abs=1e-3)
    cameras = {v: bpy.data.objects[names.camera(v)] for v in ("oblique", "top")}
    pointers = {v: obj.as_pointer() for v, obj in cameras.items()}
    for view, obj in cameras.items():
        obj["user_mark"] = view  # what the user may have put on it
    scene.camera = cameras["top"]
    settings.map_path = str(maps_dir() / "forest.txt")
    built = work.plan_and_fly(scene, settings)
    for view, pointer in pointers.items():
        obj = bpy.data.objects[names.camera(view)]
        assert obj.as_pointer() == pointer and obj.get("user_mark") == view
        assert names.part_collection("cameras") in {c.name for c in obj.users_collection}
    assert scene.camera.as_pointer() == pointers["top"]
    assert not [o for o in bpy.data.objects if o.name.startswith("qnav camera") and "." in o.name]
    forest = read_map(settings.map_path).boundary
    top = bpy.data.objects[names.camera("top")]  # moved over the forest
    assert tuple(top.location[:2]) == pytest.approx(tuple((forest[:2] + forest[3:5]) / 2), abs=0.05)
    frames, _ = flight_frames(np.asarray(built["mission"].arrays()["t"]), FPS)
    assert (scene.frame_start, scene.frame_end) == (int(frames[0]), int(frames[-1]))
    scene.frame_set(scene.frame_start + 10)
    assert bpy.ops.qnav.play_flight.poll()
    assert bpy.ops.qnav.play_flight() == {"FINISHED"}
    assert scene.frame_current == scene.frame_start  # headless it only goes to the start


def test_load_map_says_once_that_the_startup_cube_inside_the_map_is_no_block(registered):
    """The factory cube left where the map is drawn looks like a block: Load Map says once
    that it is not (and leaves it alone); a cube far outside the map is not mentioned."""
    from qnav_core.world.maps import read_map

    scene = registered
    scene.qnav.map_path = str(maps_dir() / "window.txt")
    b = read_map(scene.qnav.map_path).boundary
    cube = bpy.data.objects["Cube"]
    cube.location = tuple((b[:3] + b[3:]) / 2)  # in the middle of the map
    assert bpy.ops.qnav.load_map() == {"FINISHED"}
    assert "'Cube' is not part of the map" in scene.qnav.status
    assert bpy.data.objects.get("Cube") is cube and tuple(cube.location) == pytest.approx(
        tuple((b[:3] + b[3:]) / 2))
    scene.qnav.status = ""
    assert bpy.ops.qnav.load_map() == {"FINISHED"}
    assert "Cube" not in scene.qnav.status  # told once
    cube.location = (b[3] + 1e3, b[4] + 1e3, 0.0)  # far outside: not in the way
    del scene["qnav_told_foreign"]
    assert bpy.ops.qnav.load_map() == {"FINISHED"}
    assert "Cube" not in scene.qnav.status


def test_plan_and_fly_loads_the_compiled_kernels_once(registered, monkeypatch):
    """Without a window the first Plan & Fly loads the compiled planners and flight at once
    (``blender_addon.kernels``), so that it plans on them; later ones do not ask again."""
    from blender_addon import kernels
    from qnav_core.mission import kernels as core_kernels

    calls = []
    monkeypatch.setattr(core_kernels, "preload_kernels", lambda: calls.append(True) or False)
    monkeypatch.setitem(kernels._KERNELS, "loaded", False)
    scene = registered
    scene.qnav.map_path = str(maps_dir() / "window.txt")
    work.plan_and_fly(scene, scene.qnav)
    work.plan_and_fly(scene, scene.qnav)
    assert calls == [True] and kernels._KERNELS["loaded"]
