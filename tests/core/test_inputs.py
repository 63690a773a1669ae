"""Hostile inputs end in one line of error (exit code 2 from the command line, a qnav error from
the library), never in a traceback, a hang or a run that ignores its budget: numbers in other
scripts' digits, negative numbers in scientific notation, values far outside any sensible range,
map paths that are not map files, tiny connect steps, trajectories through obstacles, and
non-finite points, maps and trajectories handed to the library directly."""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from qnav_core.base.errors import (
    MapError,
    OptionsError,
    PlanningError,
    SimulationError,
    TrajectoryError,
    WorldError,
)
from qnav_core.base.resources import default_map_path
from qnav_core.cli.arguments import QnavArgumentParser, make_parser, map_path, number, whole_number
from qnav_core.cli.commands import build_parser
from qnav_core.flight.simulate import simulate
from qnav_core.planning import PlannerOptions, PlanningProblem, solve
from qnav_core.planning.common import MAX_CONNECT_POINTS, connect, free_volume
from qnav_core.planning.shortcut import MAX_RESAMPLE_POINTS, resample
from qnav_core.trajectory import Limits, Trajectory, TrajectoryOptions, YawProfile, build_trajectory
from qnav_core.trajectory import build as trajectory_build
from qnav_core.world import maps
from qnav_core.world.maps import Map, parse_json, parse_text, read_map
from qnav_core.world.space import World

ROOT = Path(__file__).resolve().parents[2]
FOREST = str(ROOT / "maps" / "forest.txt")
L_MAP = "boundary 0 0 0 10 10 3\nblock 0 1 0 9 10 3\n"  # an L-shaped corridor 1 m wide


def run(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qnav_core.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def error_line(out, command: str) -> str:
    """The one error line of a refused command: exit code 2, no traceback, nothing on stderr
    but argparse's usage lines (if any) before it."""
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    lines = out.stderr.rstrip("\n").split("\n")
    *before, last = lines
    assert last.startswith(f"qnav {command}: error: "), out.stderr
    if before:  # argparse's usage, then the error
        assert before[0].startswith("usage: ") and all(line.startswith(" ") for line in before[1:])
    return last


# ------------------------------------------------------------------ 1. ASCII decimal numbers


@pytest.mark.parametrize("token", ["١", "１", "1_0", " 1 ", "1 ", "0x10", "1e", "e3"])
def test_the_command_line_takes_only_ascii_decimal_numbers(tmp_path, token):
    out = run("plan", "--goal", "1", "1", token, "--out", str(tmp_path / "plan.json"))
    line = error_line(out, "plan")
    assert line.endswith(f"argument --goal: {token!r} is not a number")


def test_number_types_accept_every_ascii_form_and_refuse_the_rest():
    for text, value in (("1", 1.0), ("+.5", 0.5), ("5.", 5.0), ("-1E-3", -1e-3), ("2e+2", 200.0)):
        assert number(text) == value
    for text in ("١", "1_0", "inf", "nan", "", "1e400"):
        with pytest.raises(argparse.ArgumentTypeError):
            number(text)
    assert whole_number("-12") == -12
    for text in ("٣", "1_000", "1.0", "9" * 5000):
        with pytest.raises(argparse.ArgumentTypeError):
            whole_number(text)


def test_a_whole_number_setting_refuses_other_digits(tmp_path):
    out = run("plan", "--seed", "٣", "--out", str(tmp_path / "plan.json"))
    assert error_line(out, "plan").endswith("argument --seed: '٣' is not a whole number")


def test_a_huge_bad_token_is_not_echoed_whole(tmp_path):
    token = "x" * 100_000  # an argument may have at most 128 kB on Linux
    out = run("fly", "--gusts", token, "--out", str(tmp_path / "out"))
    line = error_line(out, "fly")
    assert line.endswith(f"argument --gusts: {'x' * 40!r}... is not a number") and len(line) < 200


def test_map_files_take_only_ascii_decimal_numbers(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("boundary 0 0 0 10 10 10\nblock 1 1 1 ١ 2 2\n", encoding="utf-8")
    assert error_line(run("check", str(bad)), "check").endswith(f"{bad}:2: block: '١' is not a number")
    for token in ("１", "1_0"):
        with pytest.raises(MapError, match=f"m.txt:1: boundary: '{token}' is not a number"):
            parse_text(f"boundary 0 0 0 {token} 1 1\n", "m.txt")
    with pytest.raises(MapError, match="not a finite number"):  # the existing message stays
        parse_text("boundary 0 0 0 1 1 nan\n", "m.txt")


def test_a_megabyte_bad_token_in_a_map_is_cut_to_forty_characters(tmp_path):
    path = tmp_path / "huge_token.txt"
    path.write_text("boundary 0 0 0 10 10 10\nblock 0 0 0 1 1 " + "7" * 5 + "z" * 10_000_000 + "\n")
    with pytest.raises(MapError) as caught:
        read_map(path)
    message = str(caught.value)
    assert message.endswith(f"huge_token.txt:2: block: {'77777' + 'z' * 35!r}... is not a number")
    assert len(message) < 200 + len(str(path))


def test_json_integers_too_long_for_python_are_refused_as_not_finite():
    digits = "1" * 5000  # Python refuses to convert more than 4300 digits to an int
    text = json.dumps({"bounds": {"extents": [0, 1, 0, 1, 0, 1]}})
    text = text.replace("[0, 1, 0, 1, 0, 1]", f"[0, {digits}, 0, 1, 0, 1]")
    with pytest.raises(MapError, match=r"bounds.extents: 1{40}\.\.\. is not a finite number"):
        parse_json(text, "w.json")


# ---------------------------------------------------- 2. negative numbers in scientific notation


def test_negative_scientific_notation_is_a_value_not_an_option():
    args = build_parser().parse_args(["fly", "--goal", "1", "1", "-1e-3", "--wind", "0", "0", "-1e1",
                                      "--start", "-.5e0", "1", "1", "--out", "x"])
    assert args.goal == [1.0, 1.0, -1e-3] and args.wind == [0.0, 0.0, -10.0]
    assert args.start == [-0.5, 1.0, 1.0]
    parser = make_parser(prog="p")
    parser.add_argument("--x", type=float)
    assert parser.parse_args(["--x", "-2E+3"]).x == -2000.0


def test_a_negative_exponent_reaches_the_range_check(tmp_path):
    out = run("fly", "--wind", "0", "0", "-1e4", "--out", str(tmp_path / "out"))
    assert error_line(out, "fly").endswith("argument --wind: -10000 is outside -50 <= wind <= 50")


def test_the_render_batch_script_uses_the_same_parser():
    spec = importlib.util.spec_from_file_location("render_batch", ROOT / "scripts" / "render_batch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    parser = module.build_parser()
    assert isinstance(parser, QnavArgumentParser)
    args, extra = parser.parse_known_args(["--out", "x", "a.txt", "-1e-3"])  # a value, not an option
    assert args.maps == ["a.txt", "-1e-3"] and extra == []


# --------------------------------------------------------------------------------- 3. ranges


@pytest.mark.parametrize(("args", "message"), [
    (["fly", "--v-max", "1e308"], "argument --v-max: 1e+308 is outside 0 < v_max <= 30"),
    (["fly", "--a-max", "51"], "argument --a-max: 51 is outside 0 < a_max <= 50"),
    (["fly", "--wind", "1e300", "0", "0"], "argument --wind: 1e+300 is outside -50 <= wind <= 50"),
    (["fly", "--gusts", "1e300"], "argument --gusts: 1e+300 is outside 0 <= gusts <= 50"),
    (["fly", "--step", "1e-5"], "argument --step: 1e-05 is outside 0.001 <= step"),
    (["plan", "--time-budget", "3601"], "argument --time-budget: 3601 is outside 0 < time_budget <= 3600"),
    (["plan", "--iterations", "100000000000000000000"],
     "argument --iterations: 100000000000000000000 is outside 1 <= iterations <= 10000000"),
    (["plan", "--seed", str(2**32)], f"argument --seed: {2**32} is outside 0 <= seed <= {2**31 - 1}"),
    (["plan", "--start", "1e7", "1", "1"], "argument --start: 1e+07 is outside -1e6..1e6 m"),
    (["plan", "--step", "100"], "--step: 100 m is more than the map's diagonal, 28.72 m"),
])
def test_values_outside_their_range_are_refused_in_one_line(tmp_path, args, message):
    out = run(*args, "--out", str(tmp_path / "out"))
    assert error_line(out, args[0]).endswith(message)


def test_map_coordinates_are_within_a_million_metres(tmp_path):
    huge = tmp_path / "huge.txt"
    huge.write_text("boundary 0 0 0 1e308 1e308 1e308\nstart 1 1 1\ngoal 5 5 5\n")
    assert error_line(run("check", str(huge)), "check").endswith(
        f"{huge}:1: boundary: 1e+308 is outside -1e6..1e6 m")
    with pytest.raises(MapError, match=r"m.txt:2: block: -2e\+06 is outside -1e6..1e6 m"):
        parse_text("boundary 0 0 0 1 1 1\nblock -2e6 0 0 1 1 1\n", "m.txt")
    with pytest.raises(MapError, match=r"m.txt:2: goal: 1e\+07 is outside"):
        parse_text("boundary 0 0 0 1 1 1\ngoal 0.5 0.5 1e7\n", "m.txt")
    world = {"bounds": {"extents": [0, 1, 0, 1, 0, 1]}, "start": [0.5, 0.5, 2e6]}
    with pytest.raises(MapError, match=r"w.json: start: 2e\+06 is outside -1e6..1e6 m"):
        parse_json(json.dumps(world), "w.json")


def test_settings_ranges_hold_in_the_library_too():
    for make in (lambda: Limits(v_max=31.0), lambda: Limits(a_max=60.0),
                 lambda: PlannerOptions(step=1e-4), lambda: PlannerOptions(seed=2**32),
                 lambda: PlannerOptions(time_budget=4000.0),
                 lambda: PlannerOptions(max_iterations=10**8)):
        with pytest.raises(OptionsError):
            make()
    assert PlannerOptions(step=1e-3).step == 1e-3  # the 1 mm floor itself is allowed


def test_a_step_longer_than_the_map_is_refused_by_plan():
    m = read_map(FOREST)
    world = World(m, 0.25)
    with pytest.raises(OptionsError, match=r"--step: 30 m is more than the map's diagonal, 28.72 m"):
        solve(PlanningProblem.in_world(world, m.start, m.goal), PlannerOptions(step=30.0, max_iterations=10))


def test_free_volume_and_connect_survive_a_boundary_beyond_floats():
    # Map files cannot give such a boundary (1e6 m at most); a Map built directly can.
    boundary = np.array([-1e307, -1e307, -1e307, 1e307, 1e307, 1e307])  # volume 8e921
    world = World(Map(boundary=boundary, blocks=np.zeros((0, 6)), colors=np.zeros((0, 3))), 0.0)
    volume = free_volume(world, np.random.default_rng(0), samples=100)
    assert np.isfinite(volume) and volume > 1e300
    assert connect(world, [-1e307, 0, 0], [1e307, 1e307, 0], 0.6) == []  # no NaN steps, no error
    widest = SimpleNamespace(bound_lo=np.full(3, -1.7e308), bound_hi=np.full(3, 1.7e308),
                             points_free=lambda p: np.ones(len(p), dtype=bool))
    assert np.isfinite(free_volume(widest, np.random.default_rng(0), samples=100))
    with pytest.raises(WorldError, match="boundary .* is not finite"):  # extents beyond floats
        World(Map(boundary=np.r_[np.full(3, -1e308), np.full(3, 1e308)], blocks=np.zeros((0, 6)),
                  colors=np.zeros((0, 3))), 0.0)


# ------------------------------------------------------------------- 4. map files and paths


def test_a_fifo_is_refused_instead_of_blocking_forever(tmp_path):
    fifo = tmp_path / "map.fifo"
    os.mkfifo(fifo)
    out = run("check", str(fifo), timeout=20)
    assert error_line(out, "check").endswith(f"{fifo}: is a FIFO, not a map file")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_a_device_is_refused_instead_of_read_until_memory_runs_out():
    with pytest.raises(MapError, match="/dev/zero: is a character device, not a map file"):
        read_map("/dev/zero")


def test_map_files_have_a_size_cap_checked_before_and_while_reading(tmp_path, monkeypatch):
    monkeypatch.setattr(maps, "MAX_MAP_BYTES", 16)
    path = tmp_path / "big.txt"
    path.write_text("boundary 0 0 0 10 10 10\n")
    with pytest.raises(MapError, match="big.txt: 24 bytes, more than the 16 a map file may have"):
        read_map(path)
    status = Path("/proc/self/status")  # a regular file whose stat says 0 bytes
    if status.exists():
        with pytest.raises(MapError, match="more than the 16 bytes a map file may have"):
            read_map(status)


def test_an_empty_map_path_is_an_error_not_the_default_map(tmp_path):
    assert error_line(run("check", ""), "check").endswith("argument MAP: '': empty map path")
    out = run("fly", "", "--out", str(tmp_path / "out"))
    assert error_line(out, "fly").endswith("argument MAP: '': empty map path")
    with pytest.raises(MapError, match="^'': empty map path$"):
        read_map("")
    with pytest.raises(OptionsError, match="empty map path"):
        map_path(argparse.Namespace(map=""))
    assert map_path(argparse.Namespace(map=None)) == default_map_path()
    assert map_path(argparse.Namespace(map="x.txt")) == "x.txt"
    with pytest.raises(MapError, match="is a directory, not a map file"):  # unchanged
        read_map(tmp_path)


# ------------------------------------------------------------------------------ 5. tiny steps


def test_a_tiny_step_is_refused_and_a_millimetre_step_plans(tmp_path):
    out = run("plan", "--step", "1e-5", "--out", str(tmp_path / "plan.json"))
    assert error_line(out, "plan").endswith("argument --step: 1e-05 is outside 0.001 <= step")
    # The 1 mm floor plans: by iterations (deterministic), and within a time budget (each RRT*
    # iteration then lays up to MAX_CONNECT_POINTS nodes, stopping at the deadline). The budget
    # is generous: the search has 80 % of it, and a loaded machine must still find the path.
    for budget in (["--planner", "rrtconnect", "--iterations", "200"], ["--time-budget", "2"]):
        out = run("plan", "--step", "1e-3", *budget, "--out", str(tmp_path / "plan.json"), "--force")
        assert out.returncode == 0, out.stderr
        assert json.loads((tmp_path / "plan.json").read_text())["status"] == "success"


def test_connect_and_resample_are_bounded_whatever_the_step():
    m = read_map(FOREST)
    world = World(m, 0.25)
    points = connect(world, [1.0, 1.0, 1.0], [1.0, 1.0, 4.0], 1e-9)  # a free vertical line
    assert len(points) == MAX_CONNECT_POINTS
    assert np.allclose(np.diff(np.asarray(points)[:, 2]), 1e-9)  # still every step, just fewer
    assert connect(world, [1.0, 1.0, 1.0], [1.0, 1.0, 4.0], 0.5)[-1] == [1.0, 1.0, 4.0]
    path = np.array([[1.0, 1.0, 1.0], [19.0, 1.0, 1.0], [19.0, 19.0, 2.0]])
    dense = resample(path, 1e-9)
    assert len(dense) <= MAX_RESAMPLE_POINTS + len(path)
    assert np.allclose(dense[[0, -1]], path[[0, -1]])


# -------------------------------------------------------------------------- 6. trajectories


def test_a_leg_through_an_obstacle_fails_fast():
    world = World(parse_text(L_MAP), 0.25)
    with pytest.raises(TrajectoryError, match=r"leg 0 from .* \(it passes through an obstacle\)"):
        build_trajectory(np.array([[1.0, 0.5, 1.5], [9.5, 9.0, 1.5]]), world)  # across the block


def test_a_waypoint_outside_the_boundary_fails_fast():
    world = World(parse_text(L_MAP), 0.25)
    with pytest.raises(TrajectoryError, match=r"waypoint 2 is outside the boundary"):
        build_trajectory(np.array([[1.0, 0.5, 1.5], [9.5, 0.5, 1.5], [9.5, 0.5, 40.0]]), world)


def test_repair_stops_at_the_inserted_waypoint_cap(monkeypatch):
    world = World(parse_text(L_MAP), 0.25)
    waypoints = np.array([[1.0, 0.5, 1.5], [9.5, 0.5, 1.5], [9.5, 9.0, 1.5]])
    assert build_trajectory(waypoints, world, TrajectoryOptions(max_leg=None)).info[
        "inserted_waypoints"] > 0  # this corner needs repair
    monkeypatch.setattr(trajectory_build, "MAX_INSERTED_WAYPOINTS", 0)
    with pytest.raises(TrajectoryError, match="would insert more than 0 waypoints"):
        build_trajectory(waypoints, world, TrajectoryOptions(max_leg=None))


@pytest.mark.parametrize(("waypoints", "message"), [
    ([[0, 0, 1], [1, np.nan, 1]], r"waypoint 1 \[1.0, nan, 1.0\] is not finite"),
    ([[0, 0, 1], [np.inf, 0, 1]], "is not finite"),
    ([[0, 0, 1], [0, 0, 1]], "at least two distinct waypoints"),
    ([[0, 0, 1]], "at least two distinct waypoints"),
    ([[0, 0], [1, 1]], r"\(N, 3\)"),
])
def test_bad_waypoints_are_a_trajectory_error(waypoints, message):
    with pytest.raises(TrajectoryError, match=message):
        build_trajectory(np.array(waypoints, dtype=float))


# ------------------------------------------------------------------- 7. library entry points


def test_a_map_with_nan_boxes_is_refused_by_world():
    boundary = np.array([0.0, 0, 0, 10, 10, 10])
    for blocks in ([[1.0, 1, 1, np.nan, 2, 2]], [[1.0, 1, 1, np.inf, 2, 2]]):
        m = Map(boundary=boundary, blocks=np.array(blocks), colors=np.zeros((1, 3)), source="m")
        with pytest.raises(WorldError, match=r"m: block 0 .* is not finite"):
            World(m, 0.25)
    m = Map(boundary=np.array([0.0, 0, 0, np.nan, 10, 10]), blocks=np.zeros((0, 6)),
            colors=np.zeros((0, 3)), source="m")
    with pytest.raises(WorldError, match="boundary .* is not finite"):
        World(m, 0.25)
    with pytest.raises(WorldError, match="margin"):
        World(read_map(FOREST), float("nan"))


@pytest.mark.parametrize(("start", "message"), [
    ([np.nan, 1.0, 1.0], r"start \(nan, 1, 1\) is not a finite point"),
    ([np.inf, 1.0, 1.0], "is not a finite point"),
    ([1.0, 1.0], r"start: a point has 3 coordinates"),
])
def test_plan_refuses_points_that_are_not_finite_points(start, message):
    m = read_map(FOREST)
    with pytest.raises(PlanningError, match=message):
        solve(PlanningProblem.in_world(World(m, 0.25), start, m.goal), PlannerOptions(max_iterations=10))


def _line_trajectory(duration: float, coeff: float = 0.0) -> Trajectory:
    coeffs = np.zeros((1, 3, 8))
    coeffs[0, :, 0] = (0.0, 0.0, 1.0)
    coeffs[0, 0, 1] = coeff
    knots = np.array([0.0, duration])
    with np.errstate(invalid="ignore"):  # inf * 0 in the derivatives: NaN, as it should be
        return Trajectory(knots, coeffs, np.array([[0.0, 0, 1], [0.0, 0, 1]]),
                          YawProfile.constant(knots))


@pytest.mark.parametrize(("trajectory", "message"), [
    (lambda: _line_trajectory(1.0, np.nan), "coeffs are not all finite"),
    (lambda: _line_trajectory(1.0, np.inf), "coeffs are not all finite"),
    (lambda: _line_trajectory(0.0), "duration must be a finite number > 0, got 0"),
    (lambda: _line_trajectory(-1.0), "duration must be a finite number > 0, got -1"),
    (lambda: _line_trajectory(np.inf), "duration must be a finite number > 0, got inf"),
])
def test_simulate_refuses_a_trajectory_that_is_not_finite(trajectory, message):
    with pytest.raises(SimulationError, match=message):
        simulate(trajectory())


def test_simulate_refuses_bad_timing_arguments():
    trajectory = _line_trajectory(1.0)
    with pytest.raises(SimulationError, match="timeout_s must be a finite number > 0"):
        simulate(trajectory, timeout_s=float("nan"))
    with pytest.raises(SimulationError, match="hold_s must be a finite number >= 0"):
        simulate(trajectory, hold_s=-1.0)


ENCODED_MAP = "# a window\nboundary 0 0 0 10 10 5\nblock 4 0 0 5 10 5\nstart 1 1 1\ngoal 9 9 1\n"


@pytest.mark.parametrize("data", [
    ENCODED_MAP.replace("\n", "\r").encode(),             # classic Mac: read as "empty map"
    ENCODED_MAP.replace("\n", "\r\n").encode("utf-8-sig"),
    ENCODED_MAP.encode("utf-16"),                          # with its BOM: "contains NUL bytes"
    b"\xfe\xff" + ENCODED_MAP.replace("\n", "\r").encode("utf-16-be"),
], ids=["cr-only", "utf8-bom-crlf", "utf16", "utf16be-cr"])
def test_map_files_in_other_line_ends_and_encodings_read_alike(tmp_path, data):
    from qnav_core.world.maps import read_map

    plain, other = tmp_path / "plain.txt", tmp_path / "other.txt"
    plain.write_bytes(ENCODED_MAP.encode())
    other.write_bytes(data)
    a, b = read_map(plain), read_map(other)
    assert np.array_equal(a.boundary, b.boundary) and np.array_equal(a.blocks, b.blocks)
    assert np.array_equal(a.start, b.start) and np.array_equal(a.goal, b.goal)


def test_utf16_without_a_bom_is_named(tmp_path):
    from qnav_core.base.errors import MapError
    from qnav_core.world.maps import read_map

    path = tmp_path / "m.txt"
    path.write_bytes(ENCODED_MAP.encode("utf-16-le"))
    with pytest.raises(MapError, match="UTF-16LE without a byte-order mark"):
        read_map(path)
