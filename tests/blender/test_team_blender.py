"""A team of drones in Blender (issue 28, item 6): marker pairs made in the map editor fly as a
team, every drone is drawn in its own colour and collections along its own flown states, Save
Map writes the team file beside the map, a team file chosen in the panel draws its pairs, bad
team files are one line, and a team's folder renders stills and a video with every drone.

One small team (three Crazyflies swapping corners round a pillar, an iteration budget) is flown
once for the module; the references are the files it wrote (mission.npz read with numpy,
report.json with json, the team file with csv), never the add-on's own reading of them."""

from __future__ import annotations

import colorsys
import csv
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tools import decode_video, needs_tool, subprocess_env

bpy = pytest.importorskip("bpy")

import blender_addon  # noqa: E402
from blender_addon import draw as builders  # noqa: E402
from blender_addon import layers, names, panels, work  # noqa: E402
from qnav_core.mission.options import MissionOptions  # noqa: E402
from qnav_core.team.colours import PALETTE  # noqa: E402
from qnav_core.team.roster import Roster  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "render_mission.py"
ROOM = """\
boundary 0 0 0 6 6 3
block 2.5 2.5 0 3.5 3.5 2 120 120 120
start 1 1 1
goal 5 5 1
"""
"""A 6 x 6 x 3 m room with a grey pillar; the map's own mission becomes the team's first drone."""
CURSORS = ((5.0, 5.0, 1.0), (1.0, 5.0, 1.0))
"""Where the 3D cursor is when Add Drone adds drone2 and drone3: their starts; their goals are
the mirror images through the room's centre, (1, 1, 1) and (5, 1, 1)."""
EXPECTED = {"drone1": ((1, 1, 1), (5, 5, 1)), "drone2": ((5, 5, 1), (1, 1, 1)),
            "drone3": ((1, 5, 1), (5, 1, 1))}
FLIGHT = MissionOptions.of(seed=1, time_budget=None, iterations=400, drone="crazyflie")
"""An iteration budget: the same joint plan on any machine (drone3 then waits 0.5 s)."""


def load(scene, path: Path) -> None:
    scene.qnav.map_path = str(path)
    scene.qnav.drone = "crazyflie"
    work.load_map(scene, scene.qnav)


def add_drones(scene) -> None:
    for cursor in CURSORS:
        scene.cursor.location = cursor
        assert bpy.ops.qnav.add_drone() == {"FINISHED"}


@pytest.fixture(scope="module")
def team(tmp_path_factory):
    """The team of the map editor's marker pairs, prepared as Plan & Fly prepares it, flown once
    (with an iteration budget instead of the panel's time budget) and written as ``qnav fly
    --team`` writes its folder."""
    from qnav_core.base.outputs import OutputFolder
    from qnav_core.team.folder import team_outputs, write_team_outputs

    base = tmp_path_factory.mktemp("team")
    room = base / "room.txt"
    room.write_text(ROOM)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender_addon.register()
    try:
        scene = bpy.context.scene
        load(scene, room)
        add_drones(scene)
        job = work.prepare(scene.qnav)
    finally:
        blender_addon.unregister()
        bpy.ops.wm.read_factory_settings(use_empty=True)
    heard: list[tuple[float, str]] = []
    outcome = dataclasses.replace(job, options=FLIGHT).fly(lambda f, t: heard.append((f, t)))
    folder = OutputFolder(base / "out", team_outputs(outcome.missions))
    folder.open()
    try:
        write_team_outputs(outcome, folder)
        folder.finish()
    finally:
        folder.close()
    return dataclasses.make_dataclass("Team", ["room", "job", "outcome", "heard", "out"])(
        room, job, outcome, heard, base / "out")


def test_marker_pairs_fly_as_a_team_with_a_status_line_per_drone(team):
    roster = team.job.team
    assert isinstance(roster, Roster)  # no team file: the scene's pairs
    assert [(m.name, tuple(m.start), tuple(m.goal)) for m in roster.members] == [
        (name, start, goal) for name, (start, goal) in EXPECTED.items()]
    assert team.job.note == ("planned the scene as edited: the team of its 3 marker pairs (Save"
                             " Map keeps the edits)")
    report = json.loads((team.out / "report.json").read_text())
    assert report["status"] == "success", report["message"]
    assert [d["name"] for d in report["drones"]] == list(EXPECTED)
    texts = [text for _, text in team.heard]
    for k, name in enumerate(EXPECTED, start=1):
        assert any(t.startswith(f"plan: {name} ({k} of 3): planned") for t in texts), name
        assert f"flight: {name} ({k} of 3): flown, success" in texts
    flights = [f for f, t in team.heard if t.startswith("flight: ")]
    assert all(0.0 <= f <= 1.0 for f in flights) and flights == sorted(flights)


def srgb_to_linear(c: float) -> float:
    """The sRGB transfer function's inverse (IEC 61966-2-1), written out for the test."""
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def palette_rgb(k: int) -> np.ndarray:
    code = PALETTE[k]
    return np.array([int(code[i:i + 2], 16) for i in (1, 3, 5)]) / 255.0


def test_the_palette_is_saturated_and_distinguishable():
    rgb = np.array([palette_rgb(k) for k in range(len(PALETTE))])
    hsv = np.array([colorsys.rgb_to_hsv(*c) for c in rgb])
    assert len(PALETTE) >= 8 and hsv[:, 1].min() > 0.4  # no grey: blocks and ground are grey
    gaps = np.linalg.norm(rgb[:, None] - rgb[None], axis=2) + np.eye(len(rgb))
    assert gaps.min() > 0.25


def flown(out: Path, name: str) -> dict:
    with np.load(out / name / "mission.npz") as npz:
        return {key: npz[key] for key in ("t", "pos")}


def test_every_drone_flies_in_its_own_colour_and_collections(team, registered):
    scene, s = registered, registered.qnav
    load(scene, team.room)
    built = work.draw(scene, s, team.outcome)
    assert built["drones"] == 3
    fps = scene.render.fps
    ends = []
    for k, name in enumerate(EXPECTED):
        group = bpy.data.collections[names.team_collection(name)]
        assert {c.name for c in group.children} == {
            names.team_collection(name, part) for part in ("path", "trajectory", "drone")}
        root = bpy.data.objects[names.of_drone(names.DRONE, name)]
        trail = bpy.data.objects[names.of_drone(names.TRAIL, name)]
        assert root.users_collection[0].name == names.team_collection(name, "drone")
        linear = [srgb_to_linear(c) for c in palette_rgb(k)]
        assert trail.data.materials[0].diffuse_color[:3] == pytest.approx(linear, abs=1e-6)
        data = flown(team.out, name)
        ends.append(1 + math.ceil(data["t"][-1] * fps))  # the last frame shows the last state
        for t in (0.1, 0.4, 1.5, 3.0, float(data["t"][-1])):  # 0.1 and 0.4: drone3 still waits
            frame = 1 + round(t * fps)
            scene.frame_set(frame)
            i = min(np.searchsorted(data["t"], (frame - 1) / fps), len(data["t"]) - 1)
            assert np.allclose(root.matrix_world.translation, data["pos"][i], atol=1e-4), (name, t)
        for point, where in zip(("start", "goal"), EXPECTED[name]):
            marker = bpy.data.objects[names.team_marker(point, name)]
            assert tuple(marker.location) == pytest.approx(where)
            assert marker.color[:3] == pytest.approx(linear, abs=1e-6)
    scene.frame_set(2)
    assert np.allclose(bpy.data.objects["qnav drone drone3"].matrix_world.translation,
                       EXPECTED["drone3"][0], atol=2e-3)  # hovering out its start delay
    assert (scene.frame_start, scene.frame_end) == (1, max(ends))
    assert bpy.data.objects[names.marker("start")].hide_viewport  # the map's own: not flown
    # Hiding one drone's collection hides it alone; the Show toggles reach every drone.
    bpy.context.view_layer.layer_collection.children[names.COLLECTION].children[
        names.team_collection("drone2")].hide_viewport = True
    visible = {name: bpy.data.objects[names.of_drone(names.DRONE, name)].visible_get()
               for name in EXPECTED}
    assert visible == {"drone1": True, "drone2": False, "drone3": True}
    s.show_trail = False
    assert all(bpy.data.objects[names.of_drone(names.TRAIL, n)].hide_viewport for n in EXPECTED)
    assert not any(o.hide_viewport for o in layers.objects("drone"))


def report_labels() -> list[str]:
    log: list = []
    layout = type("L", (), {"__getattr__": lambda self, name: (
        (lambda *a, **k: self) if name in ("row", "column", "box")
        else (lambda *a, **k: log.append((name, a, k))))})()
    panels.draw_report(layout, bpy.context.scene.qnav)
    return [k.get("text", "") for name, _, k in log if name == "label"]


def test_the_panel_reports_the_team_and_its_closest_pair(team, registered):
    scene = registered
    load(scene, team.room)
    work.draw(scene, scene.qnav, team.outcome)
    report = json.loads((team.out / "report.json").read_text())
    pair = report["closest_pair"]
    labels = report_labels()
    assert "Last mission: success" in labels
    assert "Team: 3 drones (drone1, drone2, drone3)" in labels
    assert (f"Closest pair: {pair['drones'][0]}-{pair['drones'][1]}, d = {pair['d']:.2f} at"
            f" {pair['t_s']:.2f} s (separation 0.16 x 0.40 m)") in labels
    for row in report["drones"]:
        line = next(t for t in labels if t.startswith(f"{row['name']}: "))
        assert f"flight {row['flight_time_s']:.2f} s" in line
        assert f"clearance {row['min_clearance_m']:.3f} m" in line
        assert ("delay 0.5 s" in line) == (row["start_delay_s"] == 0.5)
    assert not any(t.startswith("Path length") for t in labels)  # one drone's rows: not a team's


def read_team(path: Path) -> list[tuple[str, tuple, tuple]]:
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    return [(r["name"], tuple(float(r[c]) for c in ("sx", "sy", "sz")),
             tuple(float(r[c]) for c in ("gx", "gy", "gz"))) for r in rows]


def scene_pairs() -> list[tuple[str, tuple, tuple]]:
    markers = builders.team_markers()
    return [(name, tuple(markers[name]["start"].location), tuple(markers[name]["goal"].location))
            for name in ("drone1", "drone2", "drone3")]


def test_save_map_writes_the_team_beside_the_map_and_a_team_file_draws_its_pairs(
        registered, tmp_path):
    scene, s = registered, registered.qnav
    room = tmp_path / "room.txt"
    room.write_text(ROOM)
    load(scene, room)
    add_drones(scene)
    bpy.data.objects[names.team_marker("goal", "drone3")].location = (5.0, 1.25, 1.5)
    assert work.unsaved_edits(s) == "the team's 3 drones (no team file)"
    assert bpy.ops.qnav.save_map(filepath=str(room)) == {"FINISHED"}
    saved = tmp_path / "room.team.csv"
    assert read_team(saved) == scene_pairs()  # every number as Blender holds it
    assert read_team(saved)[0][1:] == ((1.0, 1.0, 1.0), (5.0, 5.0, 1.0))  # the map's mission
    assert s.team_path == str(saved) and work.unsaved_edits(s) == ""
    # The file drawn again from the panel: the same pairs, nothing to save.
    assert bpy.ops.qnav.load_map(discard_edits=True) == {"FINISHED"}
    assert scene_pairs() == read_team(saved) and work.unsaved_edits(s) == ""
    job = work.prepare(s)
    assert isinstance(job.team, Roster) and [m.name for m in job.team.members] == [
        "drone1", "drone2", "drone3"]
    s.team_path = ""  # no team file named: the scene's pairs still fly
    assert [m.name for m in work.prepare(s).team.members] == ["drone1", "drone2", "drone3"]
    s.team_path = str(saved)
    bpy.data.objects[names.team_marker("start", "drone2")].location.x = 4.5
    assert work.unsaved_edits(s) == "the team: drone2 moved"
    before = saved.read_text()
    assert bpy.ops.qnav.save_map(filepath=str(room)) == {"FINISHED"}  # its own file: replaced
    assert (tmp_path / "room.team.csv.bak").read_text() == before
    assert read_team(saved)[1][1][0] == 4.5
    # A team file of the user's beside another map's name is never replaced unasked.
    other = tmp_path / "other.team.csv"
    other.write_text("name,sx,sy,sz,gx,gy,gz\nmine,1,1,1,2,2,2\n")
    with pytest.raises(RuntimeError, match=r"other.team.csv: a team file that is not this"
                                           r" scene's is there: tick \"Replace team file\""):
        bpy.ops.qnav.save_map(filepath=str(tmp_path / "other.txt"))
    assert not (tmp_path / "other.txt").exists() and "mine" in other.read_text()
    assert bpy.ops.qnav.save_map(filepath=str(tmp_path / "other.txt"),
                                 replace_team=True) == {"FINISHED"}
    assert "mine" in (tmp_path / "other.team.csv.bak").read_text()
    assert [r[0] for r in read_team(other)] == ["drone1", "drone2", "drone3"]


def test_a_team_file_chosen_in_the_panel_flies_and_a_bad_one_is_one_line(registered, tmp_path):
    scene, s = registered, registered.qnav
    room = tmp_path / "room.txt"
    room.write_text(ROOM)
    good = tmp_path / "team.csv"
    good.write_text("name,sx,sy,sz,gx,gy,gz\ncf1,1,1,1,5,5,1\ncf2,5,5,1,1,1,1\n")
    s.team_path = str(good)
    load(scene, room)
    assert sorted(builders.team_markers()) == ["cf1", "cf2"]
    assert tuple(bpy.data.objects[names.team_marker("goal", "cf2")].location) == (1.0, 1.0, 1.0)
    s.team_path = str(tmp_path / "another.csv")  # another file than the pairs': the file flies
    assert work.prepare(s).team == str(tmp_path / "another.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("name,sx,sy,sz,gx,gy,gz\ncf1,1,1,1,5,5,1\ncf2,5,5,1,1,1\n")
    s.team_path = str(bad)
    with pytest.raises(work.AddonError) as raised:
        work.plan_and_fly(scene, s)
    assert str(raised.value) == f"invalid_input: {bad}:3: missing field gz"
    labels = report_labels()
    assert f"{bad}:3: missing field gz" in labels and "Last mission: invalid_input" in labels
    with pytest.raises(RuntimeError, match=r"bad.csv:3: missing field gz"):
        bpy.ops.qnav.load_map(discard_edits=True)
    assert sorted(builders.team_markers()) == ["cf1", "cf2"]  # nothing changed
    bpy.data.objects.remove(bpy.data.objects[names.team_marker("goal", "cf1")])
    s.team_path = ""
    with pytest.raises(work.AddonError, match="qnav start cf1: has no goal"):
        work.prepare(s)


def hsv(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hue (0-1), saturation and value of (..., 3) RGB in 0-1, as ``colorsys`` computes them."""
    r, g, b = np.moveaxis(rgb, -1, 0)
    top, spread = rgb.max(axis=-1), np.ptp(rgb, axis=-1)
    d = np.maximum(spread, 1e-12)
    hue = np.where(top == r, ((g - b) / d) % 6, np.where(top == g, (b - r) / d + 2,
                                                           (r - g) / d + 4)) / 6
    return hue, np.where(top > 0, spread / np.maximum(top, 1e-12), 0.0), top


def hue_pixels(png: np.ndarray, k: int, saturation: float = 0.5) -> np.ndarray:
    """Where an image shows drone k's colour: saturated pixels of its palette hue (+-15 deg).
    H.264 halves the chroma's resolution, so a video's thin rings and trails need a lower
    ``saturation``."""
    hue, sat, value = hsv(png[..., :3].astype(float) / 255.0)
    want = colorsys.rgb_to_hsv(*palette_rgb(k))[0]
    near = np.abs((hue - want + 0.5) % 1.0 - 0.5) < 15 / 360
    return near & (sat > saturation) & (value > 0.25)


def png(path: Path) -> np.ndarray:
    image = bpy.data.images.load(str(path))
    try:
        pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        return np.rint(pixels.reshape(image.size[1], image.size[0], 4) * 255)
    finally:
        bpy.data.images.remove(image)


def test_a_team_folder_renders_every_drone_in_its_colour(team, tmp_path):
    needs_tool("ffmpeg")
    out = tmp_path / "render"
    done = subprocess.run([sys.executable, str(SCRIPT), "--from-team", str(team.out),
                           "--resolution", "320x192", "--camera", "top", "--frames", "30-35",
                           "--out", str(out)], capture_output=True, text=True, timeout=600,
                          env=subprocess_env())
    assert done.returncode == 0, done.stderr[-3000:]
    assert "loaded the team of 3 drones (drone1, drone2, drone3)" in done.stderr
    stills = {p.stem: png(p) for p in out.glob("*.png")}
    assert len(stills) == 8
    for k in range(3):
        assert hue_pixels(stills["1_inflated_top"], k).sum() == 0  # the map has none of them
        assert hue_pixels(stills["4_flown_top"], k).sum() > 40, k  # each drone's trail
    video = decode_video(out / "flight_top.mp4", (320, 192))
    assert len(video) == 6
    for k in range(3):
        seen = [hue_pixels(frame, k, saturation=0.3) for frame in video]
        assert min(p.sum() for p in seen) > 20, k  # its ring, trail and trajectory: every frame
        assert (seen[0] ^ seen[-1]).sum() > 10, k  # it moved
    single = subprocess.run([sys.executable, str(SCRIPT), "--from-team", str(team.out / "drone1"),
                             "--out", str(tmp_path / "no")], capture_output=True, text=True,
                            timeout=600, env=subprocess_env())
    assert single.returncode == 2 and "Traceback" not in single.stderr
    errors = [line for line in single.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "not a team's report" in errors[0]


def test_the_team_scene_is_cleared_as_one_drones_is(team, registered):
    scene = registered
    user = {o.name for o in bpy.data.objects}
    load(scene, team.room)
    work.draw(scene, scene.qnav, team.outcome)
    assert bpy.ops.qnav.clear(discard_edits=True) == {"FINISHED"}
    assert {o.name for o in bpy.data.objects} == user
    for kind in ("meshes", "curves", "materials", "actions", "collections"):
        assert not [b for b in getattr(bpy.data, kind) if b.get(builders.TAG)], kind
    assert math.isnan(scene.qnav.last_path_length)
