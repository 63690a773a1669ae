"""The sidebar as sub-panels in the order of the work, each drawn in bpy (a recording layout
that checks every property and operator it is handed exists), the Show toggles acting on what
is drawn, the map picker, and Clear asking first."""

from __future__ import annotations

import pytest

bpy = pytest.importorskip("bpy")

import blender_addon  # noqa: E402
from blender_addon import names, panels, work  # noqa: E402
from blender_addon.ops import QNAV_OT_clear  # noqa: E402
from qnav_core.base.resources import bundled_maps, maps_dir  # noqa: E402
from qnav_core.mission.results import MissionReport, Status  # noqa: E402


@pytest.fixture
def scene(registered):
    """The factory scene with the add-on registered (``conftest.registered``)."""
    return registered


class CheckingLayout:
    """A UILayout stand-in that records what is drawn and fails on a property or an operator
    Blender would not find (a typo draws nothing in Blender, silently)."""

    def __init__(self, log: list) -> None:
        self.log = log

    def __getattr__(self, name):
        if name in ("row", "column", "box", "grid_flow", "split"):
            return lambda *a, **k: CheckingLayout(self.log)
        return lambda *a, **k: self.log.append((name, a, k))

    def prop(self, data, prop, **kw) -> None:
        assert prop in data.bl_rna.properties, prop
        self.log.append(("prop", (data, prop), kw))

    def operator(self, idname, **kw) -> None:
        module, op = idname.split(".")
        assert op in dir(getattr(bpy.ops, module)), idname
        self.log.append(("operator", (idname,), kw))


def drawn(cls) -> list:
    log: list = []
    cls.draw(type("P", (), {"layout": CheckingLayout(log)})(), bpy.context)
    return log


def test_sub_panels_in_the_order_of_the_work(scene):
    labels = [cls.bl_label for cls in panels.CLASSES]
    assert labels == ["qnav", "Map", "Mission & Planner", "Vehicle & Wind", "Show", "Run",
                      "Report"]
    top, *children = panels.CLASSES
    assert not getattr(top, "bl_parent_id", "")
    assert {cls.bl_parent_id for cls in children} == {top.__name__}
    registered = [c for c in blender_addon.classes() if issubclass(c, bpy.types.Panel)]
    assert registered == list(panels.CLASSES)  # a parent is registered before its children
    for cls in panels.CLASSES:
        assert getattr(bpy.types, cls.__name__).bl_category == "qnav"


def test_every_panel_draws_and_each_setting_is_shown_once(scene):
    work.record_report(scene.qnav, MissionReport(status=Status.SUCCESS, path_length_m=3.0))
    shown: list[str] = []
    ops: list[str] = []
    for cls in panels.CLASSES:
        assert not hasattr(cls, "poll") or cls.poll(bpy.context)
        for name, args, _ in drawn(cls):
            if name == "prop":
                shown.append(args[1])
            elif name == "operator":
                ops.append(args[0])
    from blender_addon.options import mission_settings

    settings = [spec.name for spec, _ in mission_settings()]
    assert sorted(n for n in shown if n in settings) == sorted(settings)
    assert len(shown) == len(set(shown))
    for layer in ("draw_tree", "draw_inflated", "show_path", "show_trajectory", "show_drone",
                  "show_trail", "map_choice", "map_path", "replan_on_change"):
        assert layer in shown
    assert ops.index("qnav.load_map") < ops.index("qnav.plan_fly")  # the first step comes first
    for op in ("qnav.save_map", "qnav.add_block", "qnav.cancel", "qnav.clear"):
        assert op in ops


def test_the_map_panel_holds_map_work_and_clear_stands_apart(scene):
    map_ops = [a[0] for n, a, _ in drawn(panels.VIEW3D_PT_qnav_map) if n == "operator"]
    assert map_ops == ["qnav.load_map", "qnav.save_map", "qnav.add_block", "qnav.add_drone"]
    run_ops = [a[0] for n, a, _ in drawn(panels.VIEW3D_PT_qnav_run) if n == "operator"]
    assert "qnav.clear" not in map_ops + run_ops
    assert bpy.ops.qnav.cancel.poll() is False  # nothing runs: Cancel is greyed


def test_show_toggles_hide_and_show_what_is_drawn(scene):
    s = scene.qnav
    s.map_path = str(maps_dir() / "window.txt")
    s.draw_tree = True  # off by default (test_legible checks that); here it is toggled
    work.plan_and_fly(scene, s)
    drone, trail = bpy.data.objects[names.DRONE], bpy.data.objects[names.TRAIL]
    tree = bpy.data.objects["qnav tree"]
    assert not drone.hide_viewport and not trail.hide_viewport and not tree.hide_viewport
    s.show_drone = False
    assert drone.hide_viewport and all(c.hide_viewport for c in drone.children)
    assert not trail.hide_viewport  # the trail is its own layer
    s.show_trail = False
    s.draw_tree = False
    assert trail.hide_viewport and tree.hide_viewport
    s.show_drone = True
    assert not drone.hide_viewport
    s.show_path = False
    path = bpy.data.collections[names.part_collection("path")].all_objects
    assert len(path) > 0 and all(o.hide_viewport for o in path)
    work.plan_and_fly(scene, s)  # drawn again: the toggles still hold
    assert bpy.data.objects[names.TRAIL].hide_viewport
    assert all(o.hide_viewport for o in bpy.data.collections[names.part_collection("path")].all_objects)
    assert "qnav tree" not in bpy.data.objects  # off: not built either


def test_the_map_picker_is_a_view_of_the_map_path(scene, tmp_path):
    from blender_addon import map_choice

    s = scene.qnav
    items = [identifier for identifier, _, _, _ in map_choice.items(s, bpy.context)]
    assert set(p.name for p in bundled_maps()) <= set(items)
    s.map_choice = "window.txt"
    assert s.map_path == str(maps_dir() / "window.txt")
    own = tmp_path / "my_course.txt"
    own.write_text((maps_dir() / "window.txt").read_text())
    s.map_path = str(own)
    assert s.map_choice == "FILE"
    names_shown = [name for _, name, _, _ in map_choice.items(s, bpy.context)]
    assert names_shown[-1] == "my_course.txt"  # the file by its name, not a cut path
    s.map_choice = "forest.txt"
    assert s.map_path == str(maps_dir() / "forest.txt")


class Manager:
    """The window manager's popups, recorded (the bpy module has no window to show them)."""

    def __init__(self) -> None:
        self.asked: list = []

    def invoke_confirm(self, operator, event, **kw) -> set[str]:
        self.asked.append((operator, kw))
        return {"RUNNING_MODAL"}


def test_clear_asks_before_it_removes_anything(scene):
    scene.qnav.map_path = str(maps_dir() / "window.txt")
    work.load_map(scene, scene.qnav)
    manager = Manager()
    context = type("C", (), {"window_manager": manager, "scene": scene})()
    operator = type("Op", (), {"discard_edits": False})()
    assert QNAV_OT_clear.invoke(operator, context, None) == {"RUNNING_MODAL"}
    assert len(manager.asked) == 1 and manager.asked[0][0] is operator
    assert names.BOUNDARY in bpy.data.objects  # nothing removed until confirmed
    if bpy.app.version >= (4, 1, 0):
        assert manager.asked[0][1]["confirm_text"] == "Clear"


def report_labels() -> list[str]:
    return [k.get("text", a[0] if a else "") for n, a, k in drawn(panels.VIEW3D_PT_qnav_report)
            if n == "label"]


def test_the_report_rounds_as_the_status_line_and_goes_out_of_date(scene):
    s = scene.qnav
    s.map_path = str(maps_dir() / "window.txt")
    report = work.plan_and_fly(scene, s)["report"]
    labels = report_labels()
    # The status line is the mission's message: the panel's numbers are the same text.
    flight = next(t for t in labels if t.startswith("Flight time: "))
    rms = next(t for t in labels if t.startswith("Tracking RMS: "))
    assert flight.removeprefix("Flight time: ") in s.last_message  # the status line shows it
    assert rms.removeprefix("Tracking RMS: ") in s.last_message  # the status line shows it
    clearance = next(t for t in labels if t.startswith("Min clearance: "))
    assert clearance.endswith(f"(margin {report.margin_m:.3f} m)")
    assert "Map: window.txt" in labels
    assert any("planner informed" in t and "seed 0" in t for t in labels)
    assert not any(t.startswith("Out of date") for t in labels)
    s.seed = 3  # a setting changes after the run: the report says it no longer matches
    assert any(t.startswith("Out of date") for t in report_labels())
    s.seed = 0
    assert not any(t.startswith("Out of date") for t in report_labels())
    s.map_choice = "forest.txt"
    assert any(t.startswith("Out of date") for t in report_labels())


def test_a_dash_says_why(scene):
    work.record_report(scene.qnav, MissionReport(status=Status.TIMEOUT, path_length_m=9.0,
                                                 tracking_rms_m=0.02, min_clearance_m=0.1,
                                                 margin_m=0.25))
    labels = report_labels()
    assert "Flight time: - (timed out)" in labels
    assert "Path length: 9.00 m" in labels and "Min clearance: 0.100 m (margin 0.250 m)" in labels


def test_the_run_panel_shows_progress_only_while_a_run_goes(scene):
    """A progress bar (or, before Blender 4.0, a label) with the run's stage; Cancel named and
    the report greyed under "Running..." while it goes; none of it once it has ended."""
    from types import SimpleNamespace

    from blender_addon import compat, ops

    work.record_report(scene.qnav, MissionReport(status=Status.SUCCESS, path_length_m=3.0))
    run = SimpleNamespace(alive=True, fraction=0.25, text="flight: 1.0 of 4.0 s")
    bar = "progress" if compat.HAS_PROGRESS else "label"

    def bars(log) -> list:
        return [(name, kw) for name, _, kw in log if name == bar
                and "flight: 1.0 of 4.0 s" in kw.get("text", "")]

    assert not bars(drawn(panels.VIEW3D_PT_qnav_run))
    assert "Running..." not in [kw.get("text") for _, _, kw in drawn(panels.VIEW3D_PT_qnav_report)]
    ops.RUNNING[0] = run
    try:
        shown = bars(drawn(panels.VIEW3D_PT_qnav_run))
        assert len(shown) == 1
        if compat.HAS_PROGRESS:
            assert shown[0][1]["factor"] == 0.25 and shown[0][1]["type"] == "BAR"
        report = [kw.get("text") for _, _, kw in drawn(panels.VIEW3D_PT_qnav_report)]
        assert report[0] == "Running..."
        assert not bpy.ops.qnav.plan_fly.poll() and bpy.ops.qnav.cancel.poll()
        run.alive = False  # ended: the panel no longer shows it
        assert not bars(drawn(panels.VIEW3D_PT_qnav_run))
        assert bpy.ops.qnav.plan_fly.poll() and not bpy.ops.qnav.cancel.poll()
    finally:
        ops.RUNNING[0] = None
