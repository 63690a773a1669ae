"""The mission's browser page (``qnav_core.scene.viewer``, ``qnav view``): its figure holds every
block as one box of one mesh, the path's waypoints exactly, the trajectory with its times and
speeds, a small animation moving only the drone and its trail; the page is self-contained; the
command writes it into a mission folder on the folder's manifest and says what is wrong in one
line. The page in a real browser: ``test_viewer_browser.py``."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from qnav_core.base.outputs import MANIFEST, OutputFolder
from qnav_core.base.resources import maps_dir
from qnav_core.cli import main
from qnav_core.mission.arrays import MissionArrays
from qnav_core.mission.folder import OUTPUTS, VIEW, write_outputs
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.scene import viewer
from qnav_core.scene.viewer import decode_typed_array, mission_figure

ROOT = Path(__file__).resolve().parents[2]


def map_lines(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """boundary, blocks and colours read straight from a course text file (not qnav's reader)."""
    boundary, blocks, colours = None, [], []
    for line in path.read_text().splitlines():
        words = line.split("#")[0].split()
        if words[:1] == ["boundary"]:
            boundary = np.array(words[1:7], float)
        elif words[:1] == ["block"]:
            numbers = np.array(words[1:], float)
            lo, hi = numbers[0:3], numbers[3:6]
            blocks.append(np.r_[np.minimum(lo, hi), np.maximum(lo, hi)])
            colours.append(numbers[6:9])
    return boundary, np.array(blocks), np.array(colours)


def by_meta(figure: dict) -> dict[str, dict]:
    return {trace["meta"]: trace for trace in figure["data"]}


def xyz(trace: dict) -> np.ndarray:
    return np.stack([decode_typed_array(trace[a]).astype(float) for a in "xyz"], axis=1)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """A window mission, flown and written as qnav fly writes it (plots left out)."""
    mission = run_mission(maps_dir() / "window.txt", MissionOptions.of(iterations=300, time_budget=None))
    assert mission.status == "success"
    folder = tmp_path_factory.mktemp("window")
    with OutputFolder(folder, OUTPUTS) as out:
        write_outputs(mission, out, plots=False)
        out.finish()
    return MissionArrays.load(folder / "mission.npz").to_dict(), folder


@pytest.fixture(scope="module")
def figure(flown):
    return mission_figure(flown[0], "window.txt: success")


def test_every_block_of_the_city_is_one_box_of_one_mesh():
    boundary, blocks, colours = map_lines(ROOT / "maps" / "city.txt")
    assert len(blocks) == 1213
    data = {"boundary": boundary, "blocks": blocks, "colors": colours, "margin": np.array(0.25)}
    figure = mission_figure(data)
    meshes = [t for t in figure["data"] if t["type"] == "mesh3d"]
    assert [t["meta"] for t in meshes] == ["blocks", "shells"]  # one trace each, not one per box
    mesh = meshes[0]
    corners = xyz(mesh).reshape(-1, 8, 3)
    assert len(corners) == len(blocks)
    np.testing.assert_allclose(corners.min(axis=1), blocks[:, :3], atol=1e-5 * 163)
    np.testing.assert_allclose(corners.max(axis=1), blocks[:, 3:], atol=1e-5 * 163)
    triangles = np.stack([decode_typed_array(mesh[k]) for k in "ijk"], axis=1)
    assert triangles.shape == (12 * len(blocks), 3)
    assert (triangles.reshape(-1, 36) // 8 == np.arange(len(blocks))[:, None]).all()  # its own corners
    # Each box's triangles cover its six faces: twice its surface area.
    a, b, c = (corners.reshape(-1, 3)[triangles[:, n]] for n in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).reshape(-1, 12).sum(axis=1)
    size = blocks[:, 3:] - blocks[:, :3]
    faces = 2 * (size[:, 0] * size[:, 1] + size[:, 1] * size[:, 2] + size[:, 0] * size[:, 2])
    np.testing.assert_allclose(area, faces, rtol=1e-4)
    shown = [tuple(int(v) for v in s[4:-1].split(",")) for s in mesh["vertexcolor"][::8]]
    assert shown == [tuple(int(v) for v in rgb) for rgb in colours]
    shells = xyz(meshes[1]).reshape(-1, 8, 3)
    np.testing.assert_allclose(shells.min(axis=1), blocks[:, :3] - 0.25, atol=1e-5 * 163)
    assert meshes[1]["visible"] == "legendonly" and meshes[1]["showlegend"] is True


def test_the_path_is_the_missions_waypoints_exactly(flown, figure):
    path = by_meta(figure)["path"]
    np.testing.assert_array_equal(xyz(path), flown[0]["waypoints"])
    ends = xyz(by_meta(figure)["ends"])
    np.testing.assert_array_equal(ends, [flown[0]["start"], flown[0]["goal"]])


def test_the_trajectory_is_coloured_by_speed_and_hovers_time_and_speed(flown, figure):
    data = flown[0]
    trajectory = by_meta(figure)["trajectory"]
    assert "t = %{customdata[0]" in trajectory["hovertemplate"]
    assert " s<br>speed %{customdata[1]" in trajectory["hovertemplate"]
    assert "m/s" in trajectory["hovertemplate"]
    t, speed = decode_typed_array(trajectory["customdata"]).astype(float).T
    samples = np.searchsorted(data["t_des"], t - 1e-4)
    np.testing.assert_allclose(data["t_des"][samples], t, atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(data["vel_des"][samples], axis=1), speed, rtol=1e-5,
                               atol=1e-6)
    np.testing.assert_allclose(xyz(trajectory), data["pos_des"][samples], atol=1e-5)
    assert t[0] == 0 and t[-1] == pytest.approx(data["t_des"][-1])
    assert np.diff(t).max() <= viewer.SAMPLE_STRIDE_S + 1e-9
    np.testing.assert_array_equal(decode_typed_array(trajectory["line"]["color"]),
                                  speed.astype(np.float32))
    assert trajectory["line"]["showscale"] and trajectory["line"]["cmax"] == pytest.approx(speed.max())


def test_the_tree_is_one_line_holding_every_edge_once(flown, figure):
    data = flown[0]
    nodes, parents = data["tree_nodes"], data["tree_parents"]
    points = xyz(by_meta(figure)["tree"])
    gap = np.isnan(points[:, 0])
    distance, node = cKDTree(nodes).query(np.nan_to_num(points))
    assert distance[~gap].max() < 1e-5  # every drawn point is a node (float32)
    joined = ~(gap[:-1] | gap[1:])
    drawn = [frozenset(pair) for pair in zip(node[:-1][joined].tolist(), node[1:][joined].tolist())]
    edges = {frozenset((i, int(p))) for i, p in enumerate(parents) if p >= 0}
    assert len(drawn) == len(edges) and set(drawn) == edges


def test_the_animation_moves_only_the_drone_and_its_trail(flown, figure):
    data = flown[0]
    traces = [t["meta"] for t in figure["data"]]
    trail, drone = traces.index("trail"), traces.index("drone")
    frames = figure["frames"]
    assert 2 <= len(frames) <= viewer.MAX_FRAMES
    assert all(frame["traces"] == [trail, drone] for frame in frames)
    at = np.array([xyz(frame["data"][1])[0] for frame in frames])
    times = np.array([frame["data"][1]["customdata"][0][0] for frame in frames])
    assert times[0] == 0 and times[-1] == pytest.approx(data["t"][-1], abs=1e-3)
    states = np.searchsorted(data["t"], times)
    np.testing.assert_array_equal(data["t"][states], times)  # each frame shows a flown state
    np.testing.assert_array_equal(at, data["pos"][states])
    assert np.diff(times).min() > 0
    assert np.ptp(at, axis=0).max() > 5  # it flies across the map
    last_trail = xyz(frames[-1]["data"][0])
    np.testing.assert_allclose(last_trail[-1], data["pos"][-1], atol=1e-5)
    assert len(last_trail) < 200  # the flown path's bends, not its states
    slider = figure["layout"]["sliders"][0]
    assert [s["args"][0] for s in slider["steps"]] == [[f["name"]] for f in frames]
    play, pause = figure["layout"]["updatemenus"][0]["buttons"]
    assert play["label"].startswith("Play") and play["args"][0] is None and pause["label"] == "Pause"


def test_a_mission_without_a_flight_shows_what_it_reached(flown):
    keys = ("boundary", "blocks", "colors", "margin", "start", "goal", "tree_nodes",
            "tree_parents", "waypoints_raw", "waypoints")
    figure = mission_figure({k: flown[0][k] for k in keys})
    assert [t["meta"] for t in figure["data"]] == ["blocks", "shells", "boundary", "tree", "path",
                                                   "ends"]
    assert figure["frames"] == [] and "sliders" not in figure["layout"]
    empty = mission_figure({"boundary": np.array([0, 0, 0, 1, 1, 1.0]), "blocks": np.zeros((0, 6)),
                            "colors": np.zeros((0, 3)), "margin": np.array(np.nan)})
    assert [t["meta"] for t in empty["data"]] == ["boundary"]


def test_the_figure_is_valid_plotly(figure):
    go = pytest.importorskip("plotly.graph_objects")
    go.Figure(figure)  # raises on any property plotly does not know


def test_the_page_is_self_contained(flown):
    pytest.importorskip("plotly")
    page = viewer.mission_html(flown[0], "window <b>")
    assert page.lstrip().lower().startswith(("<!doctype html>", "<html>"))
    assert "<title>window &lt;b&gt;</title>" in page
    assert re.search(r"<script[^>]*\ssrc=", page) is None and "<link" not in page  # nothing fetched
    assert len(page) > 3_000_000  # plotly.js is inside
    assert f'id="{viewer.DIV_ID}"' in page


def manifest(folder: Path) -> dict:
    return json.loads((folder / MANIFEST).read_text())["files"]


def test_qnav_view_adds_the_page_to_the_folder_and_its_manifest(flown, tmp_path, capsys):
    pytest.importorskip("plotly")
    folder = tmp_path / "mission"
    folder.mkdir()
    for name in ("report.json", "mission.npz", MANIFEST):
        (folder / name).write_bytes((flown[1] / name).read_bytes())
    before = manifest(folder)
    assert main(["view", str(folder)]) == 0
    assert f"wrote {folder / VIEW}" in capsys.readouterr().err
    after = manifest(folder)
    assert set(after) == set(before) | {VIEW} and {k: after[k] for k in before} == before
    page = (folder / VIEW).read_text()
    assert "window.txt: success" in page
    assert main(["view", str(folder)]) == 2  # there already: --force replaces it
    assert "mission.html exists; pass --force" in capsys.readouterr().err
    assert main(["view", str(folder), "--force"]) == 0
    (folder / VIEW).write_text("edited by hand\n")
    assert main(["view", str(folder), "--force"]) == 2
    assert "was not written by qnav" in capsys.readouterr().err
    assert (folder / VIEW).read_text() == "edited by hand\n"
    (folder / VIEW).unlink()
    assert main(["view", str(folder), "--out", str(tmp_path / "elsewhere.html")]) == 0
    assert (tmp_path / "elsewhere.html").stat().st_size > 3_000_000 and not (folder / VIEW).exists()
    # qnav fly --force into the folder replaces the page too: it is on the manifest as qnav's.
    assert main(["view", str(folder)]) == 0
    with OutputFolder(folder, OUTPUTS, force=True):
        assert not (folder / VIEW).exists()


@pytest.mark.parametrize("case", ["missing", "not a mission", "corrupt npz", "broken report"])
def test_qnav_view_errors_are_one_line(flown, tmp_path, case):
    folder = tmp_path / "mission"
    if case != "missing":
        folder.mkdir()
    if case in ("corrupt npz", "broken report"):
        (folder / "report.json").write_bytes((flown[1] / "report.json").read_bytes())
        (folder / "mission.npz").write_bytes((flown[1] / "mission.npz").read_bytes())
    if case == "corrupt npz":
        with open(folder / "mission.npz", "r+b") as handle:
            handle.truncate(3000)
    if case == "broken report":
        (folder / "report.json").write_text("{")
    done = subprocess.run([sys.executable, "-m", "qnav_core.cli", "view", str(folder)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"qnav view: error: {folder}"), done.stderr
    assert not (folder / VIEW).exists()


def test_without_plotly_the_page_is_skipped_with_a_note(flown, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "plotly", None)
    monkeypatch.setitem(sys.modules, "plotly.io", None)
    with OutputFolder(tmp_path / "out", OUTPUTS) as out:
        note = viewer.write_view(flown[0], out)
        out.finish()
    assert note.startswith("mission.html skipped: plotly is not installed")
    assert not (tmp_path / "out" / VIEW).exists()
    assert main(["view", str(flown[1]), "--out", str(tmp_path / "page.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "qnav view: error: plotly is not installed (pip install 'qnav[view]')"


def test_version_and_check_never_import_plotly():
    code = ("import sys; from qnav_core.cli import main; main(['--version']); main(['check']);"
            " main(['view', '--help']) if False else None;"
            " print(sorted(m for m in sys.modules if m.split('.')[0] == 'plotly'))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"
