"""Exports to real drones, checked by independent readers written here: a Horner evaluator of
the Crazyswarm CSV's 33 columns, and a replay of the Tello script's relative moves."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from qnav_core.base.errors import OptionsError
from qnav_core.base.outputs import OutputFolder
from qnav_core.base.resources import maps_dir
from qnav_core.base.settings import default_of, setting, walk
from qnav_core.cli.commands import main
from qnav_core.cli.export import add_export_arguments, export_options, export_requests
from qnav_core.export import (
    EXPORTERS,
    CrazyflieOptions,
    Export,
    Exporter,
    ExportError,
    MissionFiles,
    TelloOptions,
    export_all,
    export_paths,
    load_mission_files,
    prepare_mission,
    tello_moves,
)
from qnav_core.mission.arrays import MissionArrays
from qnav_core.mission.folder import OUTPUTS, write_outputs
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.world.maps import Map
from qnav_core.world.space import World

ORIGIN = (2.0, -1.0, 0.5)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """A window mission with yaw following the path (so the yaw polynomials are not trivial)."""
    mission = run_mission(maps_dir() / "window.txt",
                          MissionOptions.of(iterations=300, time_budget=None, yaw="follow"))
    assert mission.status == "success"
    folder = tmp_path_factory.mktemp("window")
    with OutputFolder(folder, OUTPUTS) as out:
        write_outputs(mission, out, plots=False)
        out.finish()
    return mission, folder


def read_csv(path):
    """Header and rows, with the csv module (not qnav's writer)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def horner(c, tau):
    out = np.zeros_like(tau)
    for k in range(7, -1, -1):
        out = out * tau + c[k]
    return out


def evaluate_csv(rows, t):
    """x, y, z, yaw at times t from the CSV alone: find the piece, Horner on its columns."""
    ends = np.cumsum(rows[:, 0])
    piece = np.minimum(np.searchsorted(ends, t, side="right"), len(rows) - 1)
    tau = t - (ends[piece] - rows[piece, 0])
    out = np.empty((len(t), 4))
    for axis in range(4):
        for i in range(len(t)):
            out[i, axis] = horner(rows[piece[i], 1 + 8 * axis : 9 + 8 * axis], tau[i])
    return out


def test_crazyflie_csv_reproduces_the_trajectory(flown, tmp_path, capsys):
    mission, folder = flown
    out = tmp_path / "traj.csv"
    assert main([
        "export", str(folder), "--crazyflie", str(out), "--frame-origin", *map(str, ORIGIN),
    ]) == 0
    header, rows = read_csv(out)
    assert header == ["Duration"] + [f"{a}^{k}" for a in ("x", "y", "z", "yaw") for k in range(8)]
    assert rows.shape == (mission.trajectory.n_segments, 33)
    traj = mission.trajectory
    assert rows[:, 0].sum() == pytest.approx(traj.duration, abs=1e-9)
    t = np.linspace(0.0, traj.duration, 1000)
    got = evaluate_csv(rows, t)
    want = traj.evaluate(t)
    assert np.abs(got[:, :3] - (want.pos - ORIGIN)).max() < 1e-3  # at most 1 mm
    assert np.abs(got[:, :3] - (want.pos - ORIGIN)).max() < 1e-9  # (the same polynomials)
    assert np.abs(want.yaw).max() > 0.1  # the yaw really turns
    assert np.abs(got[:, 3] - want.yaw).max() < 1e-9
    assert f"{len(rows)} pieces" in capsys.readouterr().err


def test_constant_yaw_and_refusing_to_overwrite(flown, tmp_path, capsys):
    _, folder = flown
    out = tmp_path / "traj.csv"
    out.write_text("mine\n")
    assert main(["export", str(folder), "--crazyflie", str(out), "--yaw", "90"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists; pass --force" in err[0]
    assert out.read_text() == "mine\n"  # untouched
    assert main(["export", str(folder), "--crazyflie", str(out), "--yaw", "90", "--force"]) == 0
    _, rows = read_csv(out)
    assert np.allclose(rows[:, 25], math.pi / 2) and np.allclose(rows[:, 26:], 0.0)


def test_too_many_pieces_warns_and_refit_fits(flown, tmp_path, capsys):
    mission, folder = flown
    pieces = mission.trajectory.n_segments
    limit = pieces - 3
    out = tmp_path / "long.csv"
    assert main(["export", str(folder), "--crazyflie", str(out), "--max-pieces", str(limit)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "--refit" in err and "31" in err
    assert len(read_csv(out)[1]) == pieces  # written as it is, with the warning
    fitted = tmp_path / "fitted.csv"
    assert main(["export", str(folder), "--crazyflie", str(fitted), "--max-pieces", str(limit),
                 "--refit"]) == 0
    assert "re-fitted" in capsys.readouterr().err
    _, rows = read_csv(fitted)
    assert len(rows) <= limit
    ends = evaluate_csv(rows, np.array([0.0, rows[:, 0].sum()]))[:, :3]
    assert np.allclose(ends, [mission.map.start, mission.map.goal], atol=1e-9)


def replay(script: str):
    """The commands, and the points the Tello reaches, from the take-off point at 0."""
    commands = [line for line in script.splitlines() if line and not line.startswith("#")]
    assert commands[:2] == ["command", "takeoff"] and commands[-1] == "land"
    moves = []
    for line in commands[2:-1]:
        word, *numbers = line.split()
        assert word == "go" and len(numbers) == 4
        x, y, z, speed = (int(v) for v in numbers)
        assert all(-500 <= v <= 500 for v in (x, y, z))
        assert not all(-20 <= v <= 20 for v in (x, y, z))
        assert 10 <= speed <= 100
        moves.append((x, y, z))
    return np.cumsum(np.array(moves, dtype=float), axis=0) / 100.0


def corners_of(points, tol=1e-6):
    """The polyline's corners: drop every point on the straight line of its neighbours."""
    out = [points[0]]
    for i in range(1, len(points) - 1):
        a, b, c = out[-1], points[i], points[i + 1]
        if np.linalg.norm(np.cross(b - a, c - a)) > tol * max(np.linalg.norm(c - a), 1e-12):
            out.append(b)
    return np.array(out + [points[-1]])


def distance_to_polyline(p, poly):
    best = np.inf
    for a, b in zip(poly[:-1], poly[1:]):
        t = np.clip(np.dot(p - a, b - a) / max(np.dot(b - a, b - a), 1e-18), 0, 1)
        best = min(best, np.linalg.norm(a + t * (b - a) - p))
    return best


def test_tello_script_replays_the_shortcut_path(flown, tmp_path):
    mission, folder = flown
    out = tmp_path / "tello.txt"
    assert main(["export", str(folder), "--tello", str(out), "--takeoff-height", "0.8"]) == 0
    script = out.read_text()
    assert "FACING +x" in script and "frame" in script.lower()
    start = mission.map.start
    assert abs(start[2] - 0.8) <= 0.2  # take-off leaves the Tello within a go's 20 cm of it
    visited = start + replay(script)  # so the moves start at the start
    path = corners_of(mission.trajectory.waypoints)
    rounding = math.sqrt(3) * 0.005 + 1e-9  # each axis rounded to the centimetre
    # Every point reached lies on the path; every corner (after the start) is reached.
    assert max(distance_to_polyline(p, path) for p in visited) <= rounding
    for corner in path[1:]:
        assert np.linalg.norm(visited - corner, axis=1).min() <= rounding
    assert np.linalg.norm(visited[-1] - mission.map.goal) <= rounding


def hook_world():
    """A block whose inflated face (x = 5.1) lies between a corner and the line that skips it."""
    m = Map(np.array([0, 0, 0, 10, 10, 3.0]), np.array([[3.0, 2.0, 0.0, 4.85, 4.0, 3.0]]),
            np.array([[128.0, 128.0, 128.0]]))
    return World(m, 0.25), World(m, 0.07)


def test_tiny_tello_moves_are_merged_never_emitted():
    world, body = hook_world()
    waypoints = np.array([[1, 1, 1], [4.0, 1, 1], [4.1, 1.1, 1.05], [8, 1.1, 1]])
    moves, reached = tello_moves(waypoints, np.arange(4.0), world, body, TelloOptions(1.0))
    for move in moves:
        assert max(abs(move.dx), abs(move.dy), abs(move.dz)) > 20
    assert not np.any(np.linalg.norm(reached - [4.1, 1.1, 1.05], axis=1) < 0.01)  # skipped


def test_a_merge_that_would_cut_into_a_margin_is_refused():
    world, body = hook_world()
    # B -> C is under 20 cm; skipping C, the straight move B -> D grazes the block's margin.
    waypoints = np.array([[1, 1, 1], [5.0, 1, 1], [5.15, 1.15, 1], [5.15, 5, 1]])
    assert world.segments_free(waypoints[:-1], waypoints[1:]).all()
    with pytest.raises(ExportError, match="would touch an obstacle's margin"):
        tello_moves(waypoints, np.arange(4.0), world, body, TelloOptions(1.0))


def test_ground_start_and_goal_mean_take_off_and_landing(tmp_path):
    out = tmp_path / "tello.txt"
    assert main(["export", str(maps_dir() / "window.txt"), "--start", "1", "2", "0", "--goal",
                 "9", "2", "0", "--iterations", "300", "--tello", str(out),
                 "--cruise-height", "1.2", "--takeoff-height", "0.8"]) == 0
    visited = np.array([1.0, 2.0, 0.8]) + replay(out.read_text())
    assert np.allclose(visited[0], [1, 2, 1.2], atol=0.01)  # climbs from take-off to cruise
    assert np.allclose(visited[-1], [9, 2, 1.2], atol=0.01)  # then lands straight down


def test_a_floor_start_takes_off_as_qnav_fly_does(tmp_path):
    # Without --cruise-height the mission is fly's: a vertical take-off from the floor and a
    # landing on it. The Tello's takeoff replaces the climb (no move goes down to the floor) and
    # its land the descent (the last move ends straight above the goal).
    out = tmp_path / "tello.txt"
    assert main(["export", str(maps_dir() / "window.txt"), "--start", "1", "2", "0", "--goal",
                 "9", "2", "0", "--iterations", "300", "--tello", str(out)]) == 0
    visited = np.array([1.0, 2.0, 0.8]) + replay(out.read_text())
    assert visited[:, 2].min() > 0.2  # never down to the floor before land
    assert np.allclose(visited[-1][:2], [9, 2], atol=0.01) and visited[-1][2] < 0.8


@pytest.mark.parametrize(("args", "message"), [
    (["NOWHERE", "--tello", "OUT"], "no such mission folder or map"),
    (["EMPTY", "--tello", "OUT"], "missing"),
    (["FLOWN"], "nothing to export"),
])
def test_export_errors_are_one_line(flown, tmp_path, capsys, args, message):
    empty = tmp_path / "empty"
    empty.mkdir()
    subs = {"NOWHERE": str(tmp_path / "nowhere"), "EMPTY": str(empty), "FLOWN": str(flown[1]),
            "OUT": str(tmp_path / "out.txt")}
    assert main(["export", *[subs.get(a, a) for a in args]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("qnav export: error:")
    assert not (tmp_path / "out.txt").exists()


def test_a_speed_cap_outside_the_sdk_range_is_refused_in_one_line(flown, tmp_path, capsys):
    """The settings' range check, said by argparse as every setting's is: its usage, then one
    error line naming the flag and the range; exit 2, nothing written."""
    out = tmp_path / "out.txt"
    with pytest.raises(SystemExit) as exit_:
        main(["export", str(flown[1]), "--tello", str(out), "--tello-max-speed", "150"])
    assert exit_.value.code == 2
    *usage, last = capsys.readouterr().err.rstrip("\n").split("\n")
    assert usage[0].startswith("usage: qnav export") and all(line.startswith(" ") for line in usage[1:])
    assert last == ("qnav export: error: argument --tello-max-speed: 150 is outside"
                    " 10 <= tello_max_speed <= 100")
    assert not out.exists()


def test_tello_speeds_follow_the_trajectory_capped():
    world, body = hook_world()
    waypoints = np.array([[1.0, 1, 1], [1, 1.5, 1], [1.0, 1.5, 2.5], [9, 1.5, 2.5]])
    knots = np.array([0.0, 1.0, 6.0, 86.0])  # legs at 0.5, 0.3 and 0.1 m/s
    moves, _ = tello_moves(waypoints, knots, world, body, TelloOptions(1.0, max_speed_cm_s=40))
    # 50 cm/s capped to 40; 30; 10; the 8 m leg split in two parts of 400 cm.
    assert [(m.dx, m.dy, m.dz, m.speed) for m in moves] == [
        (0, 50, 0, 40), (0, 0, 150, 30), (400, 0, 0, 10), (400, 0, 0, 10)]
    slow = np.array([0.0, 100.0, 200.0, 300.0])  # 0.005 m/s: raised to the SDK's 10 cm/s
    assert {m.speed for m in tello_moves(waypoints, slow, world, body, TelloOptions(1.0))[0]} == {10}


@pytest.mark.parametrize("seed", range(5))
def test_polyline_corners_against_cross_products(seed):
    from qnav_core.world.geometry import polyline_corners

    rng = np.random.default_rng(seed)
    corners = rng.uniform(0, 10, (6, 3))
    points = [corners[0]]
    for a, b in zip(corners[:-1], corners[1:]):  # each leg cut at random fractions
        for t in np.sort(rng.uniform(0, 1, int(rng.integers(0, 4)))):
            points.append(a + t * (b - a))
        points.append(b)
    points = np.array(points)
    assert np.allclose(points[polyline_corners(points)], corners_of(points))
    assert np.allclose(points[polyline_corners(points)], corners)
    assert len(polyline_corners(points[:1])) == 1 and len(polyline_corners(points[:0])) == 0


def test_landing_on_a_storey_floor_not_through_it():
    from qnav_core.export.tello import surface_below

    slab = np.array([[0.0, 0.0, 2.0, 10.0, 6.0, 2.3]])  # an upper floor over half the map
    m = Map(np.array([0, 0, 0, 10, 10, 5.0]), slab, np.array([[128.0, 128.0, 128.0]]))
    world, body = World(m, 0.25), World(m, 0.07)
    assert surface_below(m, [5, 3, 4]) == 2.3 and surface_below(m, [5, 8, 4]) == 0.0
    assert surface_below(m, [5, 3, 1]) == 0.0  # under the slab: the ground floor
    up = np.array([[1, 8, 1], [5, 8, 1], [5, 8, 4], [5, 3, 4.0]])  # round the slab's edge, then over it
    moves, reached = tello_moves(up, np.arange(4.0), world, body, TelloOptions(1.0))
    assert np.allclose(reached[-1], [5, 3, 4])  # lands from here onto the slab: allowed
    # Landing beside the slab's edge (5 cm from it, under the drone's 7 cm half-size) is refused.
    edge = np.array([[1, 8, 1], [5, 8, 1], [5, 8, 4], [5, 6.05, 4.0]])
    assert world.segments_free(edge[:-1], edge[1:])[:2].all()
    with pytest.raises(ExportError, match="landing straight down"):
        tello_moves(edge, np.arange(4.0), World(m, 0.0), body, TelloOptions(1.0))


def _open_world():
    m = Map(np.array([0, 0, 0, 12, 12, 6.0]), np.zeros((0, 6)), np.zeros((0, 3)))
    return World(m, 0.25), World(m, 0.07)


def test_tello_moves_on_random_paths_obey_the_sdk():
    from hypothesis import given
    from hypothesis import strategies as st

    point = st.tuples(*[st.floats(0.5, 11.5)] * 2, st.floats(0.5, 5.5))
    world, body = _open_world()

    @given(st.lists(point, min_size=2, max_size=8), st.floats(0.05, 3.0))
    def check(points, pace):
        waypoints = np.array(points)
        lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
        knots = np.r_[0.0, np.cumsum(lengths / pace + 1e-3)]
        try:
            moves, reached = tello_moves(waypoints, knots, world, body, TelloOptions(1.0))
        except ExportError as err:  # only when there is nothing a Tello could fly
            assert "under 20 cm" in str(err)
            return
        takeoff = np.array([*waypoints[0, :2], 1.0])
        origin = waypoints[0] if abs(waypoints[0, 2] - 1.0) <= 0.2 else takeoff
        visited = origin + replay("command\ntakeoff\n" + "\n".join(m.command() for m in moves)
                                  + "\nland\n")
        assert np.linalg.norm(visited[-1] - reached[-1]) < 1e-9
        poly = np.vstack([takeoff, waypoints])
        slack = math.sqrt(3) * (0.20 + 0.005) + 1e-9  # a merged corner, plus rounding
        assert max(distance_to_polyline(p, poly) for p in visited) <= slack
        assert np.linalg.norm(visited[-1] - waypoints[-1]) <= math.sqrt(3) * 0.005 + 1e-9  # goal

    check()


# --- the registry and the orchestrator (qnav_core.export.run) ---

EXPORT_FLAGS = ["--crazyflie", "--tello", "--crazyswarm", "--frame-origin", "--yaw", "--max-pieces",
                "--refit", "--takeoff-height", "--cruise-height", "--tello-max-speed"]
"""The flags ``qnav export --help`` listed for its formats before the registry existed, and the
team's ``--crazyswarm OUTDIR`` (issue 28; a team's ``--tello OUTDIR`` is the single flag's)."""


def export_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="test", exit_on_error=False)
    add_export_arguments(parser)
    return parser


def flags_of(parser: argparse.ArgumentParser) -> list[str]:
    return [s for a in parser._actions for s in a.option_strings if s not in ("-h", "--help")]


def cli_export_parser() -> argparse.ArgumentParser:
    from qnav_core.cli.commands import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["export"]


def test_the_registry_gives_exactly_the_export_flags_of_before():
    assert flags_of(export_parser()) == EXPORT_FLAGS
    assert [e.flag for e in EXPORTERS.values()] == ["--crazyflie", "--tello"]
    assert all(isinstance(e, Exporter) for e in EXPORTERS.values())
    # The same defaults, help, metavars and parsing as the command line's own.
    ours = {a.option_strings[0]: a for a in export_parser()._actions if a.option_strings}
    theirs = {a.option_strings[0]: a for a in cli_export_parser()._actions if a.option_strings}
    for flag in EXPORT_FLAGS:
        for attr in ("dest", "default", "help", "metavar", "nargs", "const", "required"):
            assert getattr(ours[flag], attr) == getattr(theirs[flag], attr), (flag, attr)
    argv = ["--frame-origin", "1", "-2", "3e-1", "--yaw", "-45", "--max-pieces", "12",
            "--takeoff-height", "0.5", "--tello-max-speed", "60"]
    parsed = vars(export_parser().parse_args(argv))
    everything = vars(cli_export_parser().parse_args(["MISSION", *argv]))
    assert parsed == {k: everything[k] for k in parsed}
    for bad in (["--frame-origin", "1", "nan", "0"], ["--yaw", "left"], ["--max-pieces", "0"],
                ["--takeoff-height", "-1"], ["--tello-max-speed", "fast"]):
        with pytest.raises(argparse.ArgumentError):
            export_parser().parse_args(bad)


def requests_of(argv: list[str]) -> list:
    return export_requests(export_parser().parse_args(argv))


def test_nothing_requested_or_one_file_twice_is_refused(tmp_path):
    with pytest.raises(ExportError, match="^nothing to export: give --crazyflie FILE.csv and/or"
                                          " --tello FILE.txt$"):
        export_paths(requests_of([]))
    same = str(tmp_path / "out")
    with pytest.raises(ExportError, match="given to both --crazyflie and --tello"):
        export_paths(requests_of(["--crazyflie", same, "--tello", same]))
    requests = requests_of(["--tello", "t.txt"])
    assert [r.exporter.name for r in requests] == ["tello"]
    assert export_paths(requests) == [Path("t.txt")]
    with pytest.raises(argparse.ArgumentError, match=r"^argument --tello-max-speed: 150 is outside"
                                                     r" 10 <= tello_max_speed <= 100$"):
        export_parser().parse_args(["--tello-max-speed", "150"])
    with pytest.raises(OptionsError, match=r"^--tello-max-speed: 150 is outside"):
        TelloOptions(max_speed_cm_s=150)
    assert requests[0].options == TelloOptions()
    assert export_options(export_parser().parse_args(["--tello", "t.txt"])) == {
        "crazyflie": CrazyflieOptions(), "tello": TelloOptions()}


EXPORT_SETTINGS = [(e, f, spec) for e in EXPORTERS.values() for _, f, spec in walk(e.options)]


@pytest.mark.parametrize(("exporter", "field", "spec"), EXPORT_SETTINGS,
                         ids=[spec.name for _, _, spec in EXPORT_SETTINGS])
def test_export_help_states_the_true_defaults(exporter, field, spec):
    action = next(a for a in cli_export_parser()._actions if spec.flag in a.option_strings)
    default = default_of(field)
    assert action.default is None and action.help.startswith(spec.help)
    shown = {None: spec.none_means(), False: "off"}.get(default)
    if shown is None:
        if isinstance(default, tuple):
            shown = " ".join(f"{v:g}" for v in default)
        elif isinstance(default, float):
            shown = f"{default:g} {spec.unit}"
        else:
            shown = str(default)
    assert action.help.endswith(f"(default: {shown})")
    parsed = export_options(cli_export_parser().parse_args(["MISSION"]))[exporter.name]
    assert getattr(parsed, field.name) == default


def test_every_hook_prepares_a_map_flown_for_export():
    map_ = Map(np.array([0, 0, 0, 10, 10, 3.0]), np.zeros((0, 6)), np.zeros((0, 3)),
               start=np.array([1.0, 2, 0]), goal=np.array([9.0, 2, 1]))
    mission = MissionOptions()
    same_map, same_mission = prepare_mission(map_, mission, {})  # every default: no change
    assert same_mission == mission
    assert np.array_equal(same_map.start, map_.start) and np.array_equal(same_map.goal, map_.goal)
    lifted, flown = prepare_mission(map_, mission, {"tello": TelloOptions(cruise_height=1.2),
                                                    "crazyflie": CrazyflieOptions(yaw="follow")})
    assert np.allclose(lifted.start, [1, 2, 1.2]) and np.allclose(lifted.goal, [9, 2, 1])
    assert flown.trajectory.yaw == "follow" and flown.planner == mission.planner
    _, constant = prepare_mission(map_, MissionOptions.of(yaw="follow"),
                                  {"crazyflie": CrazyflieOptions(yaw=90.0)})
    assert constant.trajectory.yaw == "constant"  # a constant CSV angle is flown constant


@dataclasses.dataclass(frozen=True)
class DummyOptions:
    level: int = setting(1, "--dummy-level", "how dummy", integer=True, minimum=1)


class DummyExporter:
    """A format registered by the test: its flag, its option, its build and write are used."""

    name = "dummy"
    flag = "--dummy"
    metavar = "FILE.dummy"
    help = "write a dummy file here"
    options = DummyOptions

    def __init__(self, fail: bool = False):
        self.fail = fail
        self.built: list = []

    def build(self, files, path, options) -> Export:
        self.built.append(files)
        if self.fail:
            raise ExportError("the dummy refuses")
        text = f"{files.trajectory.n_segments} pieces at level {options.level}\n"
        return Export(path, text, ("note: dummy built",), (f"qnav export: {path}: dummy",))

    def write(self, path: Path, content: object) -> None:
        path.write_text(content)


def test_a_registered_exporter_gets_its_flag_and_is_called(flown, tmp_path, monkeypatch):
    dummy = DummyExporter()
    monkeypatch.setitem(EXPORTERS, "dummy", dummy)
    parser = export_parser()
    assert flags_of(parser) == [*EXPORT_FLAGS[:2], "--dummy", *EXPORT_FLAGS[2:], "--dummy-level"]
    out, csv_out = tmp_path / "x.dummy", tmp_path / "x.csv"
    args = parser.parse_args(["--dummy", str(out), "--dummy-level", "3", "--crazyflie", str(csv_out)])
    requests = export_requests(args)
    assert [r.exporter.name for r in requests] == ["crazyflie", "dummy"]
    assert requests[1].options == DummyOptions(level=3) and requests[1].path == out
    files = load_mission_files(flown[1])
    lines = export_all(files, requests)
    assert dummy.built == [files]
    assert out.read_text() == f"{files.trajectory.n_segments} pieces at level 3\n"
    assert csv_out.exists()
    assert lines[0] == "note: dummy built" and lines[-1] == f"qnav export: {out}: dummy"
    assert lines[1].startswith(f"qnav export: {csv_out}: {files.trajectory.n_segments} pieces")


def test_a_failing_build_writes_no_file_at_all(flown, tmp_path, monkeypatch):
    files = load_mission_files(flown[1])
    csv_out, txt_out = tmp_path / "a.csv", tmp_path / "a.txt"
    # The Tello's build fails after the CSV's: a take-off point 100 m up, above the room.
    args = export_parser().parse_args(["--crazyflie", str(csv_out), "--tello", str(txt_out),
                                       "--takeoff-height", "100"])
    with pytest.raises(ExportError, match="would touch an obstacle's margin"):
        export_all(files, export_requests(args))
    monkeypatch.setitem(EXPORTERS, "dummy", DummyExporter(fail=True))
    args = export_parser().parse_args(["--crazyflie", str(csv_out), "--tello", str(txt_out),
                                       "--dummy", str(tmp_path / "a.dummy")])
    with pytest.raises(ExportError, match="the dummy refuses"):
        export_all(files, export_requests(args))
    assert list(tmp_path.iterdir()) == []  # the CSV and the script were built, never written


def test_export_all_says_what_qnav_export_says(flown, tmp_path, capsys):
    """The lines (re-fit note, pieces, piece-limit warning, Tello summary) match the CLI's."""
    mission, folder = flown
    limit = str(mission.trajectory.n_segments - 3)
    options = ["--max-pieces", limit, "--frame-origin", *map(str, ORIGIN)]
    cli_csv, cli_txt = tmp_path / "cli.csv", tmp_path / "cli.txt"
    assert main(["export", str(folder), "--crazyflie", str(cli_csv), "--tello", str(cli_txt),
                 *options]) == 0
    said = capsys.readouterr().err.strip().splitlines()
    csv_out, txt_out = tmp_path / "run.csv", tmp_path / "run.txt"
    args = export_parser().parse_args(["--crazyflie", str(csv_out), "--tello", str(txt_out),
                                       *options])
    lines = export_all(load_mission_files(folder), export_requests(args))
    assert [line.replace("run.", "cli.") for line in lines] == said
    assert "warning" in lines[1] and "Tello script" in lines[2]
    assert csv_out.read_text() == cli_csv.read_text() and txt_out.read_text() == cli_txt.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cli.csv", "cli.txt", "run.csv", "run.txt"]
    refit_args = export_parser().parse_args(["--crazyflie", str(tmp_path / "fit.csv"), "--refit",
                                             *options])
    lines = export_all(load_mission_files(folder), export_requests(refit_args))
    assert lines[0].startswith("note: re-fitted to") and len(lines) == 2  # fits: no warning


def test_a_failed_write_keeps_the_old_file(flown, tmp_path, monkeypatch):
    import os

    out = tmp_path / "traj.csv"
    out.write_text("mine\n")
    args = export_parser().parse_args(["--crazyflie", str(out)])

    def no_rename(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", no_rename)
    with pytest.raises(ExportError, match=f"^{out}: cannot write"):
        export_all(load_mission_files(flown[1]), export_requests(args))
    monkeypatch.undo()
    assert out.read_text() == "mine\n" and [p.name for p in tmp_path.iterdir()] == ["traj.csv"]


def test_mission_files_build_their_worlds_once(flown):
    files = load_mission_files(flown[1])
    spaces = files.spaces
    assert files.spaces is spaces and spaces.judged is spaces.judged and spaces.body is spaces.body
    assert files.vehicle is files.vehicle and spaces.body.margin == files.vehicle.half_size
    assert spaces.judged.margin == files.margin == flown[0].report.margin_m
    # The curve's world made again from report.json is the one the mission flew in.
    assert spaces.curve.margin == flown[0].spaces.curve.margin == flown[0].report.curve_margin_m
    again = MissionFiles.from_mission(flown[0], "now")
    assert again.spaces is flown[0].spaces and again.spaces.judged is not spaces.judged


@pytest.mark.parametrize(("change", "item"), [
    (lambda r: [r], "not a JSON object"),
    (lambda r: {**r, "status": 5}, "status"),
    (lambda r: {**r, "margin_m": None}, "margin_m"),
    (lambda r: {**r, "margin_m": "wide"}, "margin_m"),
    (lambda r: {**r, "margin_m": float("nan")}, "margin_m"),
    (lambda r: {**r, "drone": "zeppelin"}, "drone"),
    (lambda r: {**r, "parameters": ["yaw"]}, "parameters"),
    (lambda r: {**r, "parameters": {**r["parameters"], "drone": "zeppelin"}}, "parameters.drone"),
    (lambda r: {**r, "parameters": {**r["parameters"], "yaw": "spin"}}, "parameters.yaw"),
    (lambda r: {**r, "parameters": {**r["parameters"], "v_max": -1}}, "parameters.v_max"),
])
def test_a_broken_report_is_named_in_one_line(flown, tmp_path, change, item):
    folder = tmp_path / "copy"
    shutil.copytree(flown[1], folder)
    report = json.loads((folder / "report.json").read_text())
    (folder / "report.json").write_text(json.dumps(change(report)))
    with pytest.raises(ExportError) as err:
        load_mission_files(folder)
    message = str(err.value)
    assert message.startswith(f"{folder / 'report.json'}: ") and item in message
    assert "\n" not in message


def test_broken_arrays_are_named_in_one_line(flown, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(flown[1], folder)
    arrays = MissionArrays.load(folder / "mission.npz").to_dict()
    for key in ("knots", "coeffs", "t_des", "pos_des", "vel_des", "acc_des", "yaw_des", "yaw_knots",
                "t", "pos", "vel", "quat", "omega", "rotor_speeds"):
        del arrays[key]
    MissionArrays.from_dict(arrays, "x").save(folder / "mission.npz")
    with pytest.raises(ExportError, match="mission.npz: no trajectory"):
        load_mission_files(folder)
    (folder / "mission.npz").write_bytes(b"")
    with pytest.raises(ExportError, match="mission.npz: empty file"):
        load_mission_files(folder)


def test_the_mission_folder_reads_back_what_it_wrote(flown, tmp_path):
    """One module writes and reads the folder: the report, trajectory and map come back."""
    from qnav_core.mission.folder import MissionFolder, MissionFolderError

    mission, folder = flown
    found = MissionFolder.open(folder)
    report = found.read_report()
    assert report.to_dict() == json.loads((folder / "report.json").read_text())
    trajectory, map_ = found.read_flight(report)
    assert np.array_equal(trajectory.coeffs, mission.trajectory.coeffs)
    assert np.array_equal(trajectory.knots, mission.trajectory.knots)
    assert np.allclose(trajectory.yaw_profile.values, mission.trajectory.yaw_profile.values)
    assert np.array_equal(map_.blocks, mission.map.blocks) and map_.source == str(folder)
    with pytest.raises(MissionFolderError, match="nowhere: no such folder"):
        MissionFolder.open(tmp_path / "nowhere")
    (tmp_path / "a file").write_text("")
    with pytest.raises(MissionFolderError, match="a file: not a folder"):
        MissionFolder.open(tmp_path / "a file")
    with pytest.raises(MissionFolderError, match=r"report\.json: missing"):
        MissionFolder.open(tmp_path)
