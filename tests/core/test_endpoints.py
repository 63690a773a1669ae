"""The one classification of starts and goals (qnav_core.world.endpoints): free, in the margin (the
shortest way out, boundary and blocks together), on a surface (take-off, landing), or refused
with the distance and the block named; and the missions it makes possible."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from qnav_core.base.errors import PlanningError
from qnav_core.mission.results import Status
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.planning import PlannerOptions, PlanningProblem, solve
from qnav_core.world.endpoints import FLOOR, EndKind, classify_endpoint
from qnav_core.world.maps import parse_text
from qnav_core.world.space import World

COURSE = parse_text("boundary -2 0 0 20 5 6\nblock 4 0 0 5 3 6\nblock 8 1 0 9 2 1.5\n", "course.txt")
PLANNING = World(COURSE, 0.28)
BODY = 0.07


def ends(point, name="start"):
    return classify_endpoint(PLANNING, point, name, BODY)


@pytest.mark.parametrize(("point", "exit_point", "where"), [
    ((20, 2, 4), (19.72, 2, 4), "on the boundary face x = 20"),
    ((20, 5, 3), (19.72, 4.72, 3), "on the boundary edge x = 20, y = 5"),  # diagonally
    ((20, 5, 6), (19.72, 4.72, 5.72), "on the boundary corner x = 20, y = 5, z = 6"),
    ((19.9, 2, 3), (19.72, 2, 3), "0.1 m from the boundary face x = 20"),
    ((-2.05, 2, 3), (-1.72, 2, 3), "0.05 m outside the boundary at x = -2"),
    ((3.8, 2, 3), (3.72, 2, 3), "0.2 m from block 0 (line 2)"),
])
def test_in_the_margin_leaves_by_the_shortest_way(point, exit_point, where):
    end = ends(point)
    assert end.kind == EndKind.IN_MARGIN and where in end.note
    # The exit is the nearest free point over the 26 directions, by a brute-force search here:
    # every free point of a dense shell around the point is at least as far as the exit.
    assert np.allclose(end.leg[-1], exit_point, atol=1e-4)
    assert PLANNING.point_free(end.leg[-1])
    rng = np.random.default_rng(0)
    u = rng.normal(size=(20000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = rng.uniform(0, 1.0, size=(20000, 1))
    samples = np.asarray(point) + r * u
    free = PLANNING.points_free(samples)
    nearest = np.linalg.norm(samples[free] - np.asarray(point), axis=1).min()
    assert end.leg_length <= nearest * np.sqrt(3) + 1e-6  # a lattice direction is within sqrt(3)


def test_on_the_floor_takes_off_and_lands_vertically():
    start, goal = ends((1, 1, 0), "start"), ends((12, 3, 0), "goal")
    assert start.kind == goal.kind == EndKind.ON_SURFACE and start.support == FLOOR
    assert start.note == "start (1, 1, 0) on the floor: take-off to 0.28 m above it"
    assert goal.note == "goal (12, 3, 0) on the floor: landing from 0.28 m above it"
    assert np.allclose(start.leg, [[1, 1, 0], [1, 1, 0.28]], atol=1e-5)  # straight up
    assert np.allclose(goal.leg, [[12, 3, 0.28], [12, 3, 0]], atol=1e-5)  # straight down


def test_on_a_block_top_and_near_a_wall():
    top = ends((8.5, 1.5, 1.5))
    assert top.kind == EndKind.ON_SURFACE and "on top of block 1 (line 3)" in top.note
    assert np.allclose(top.leg[1], [8.5, 1.5, 1.78], atol=1e-5)
    corner = ends((0, 0.1, 0))  # on the floor 0.1 m from the wall y = 0: up, then out
    assert corner.kind == EndKind.ON_SURFACE and len(corner.leg) == 3
    assert np.allclose(corner.leg[1][:2], [0, 0.1]) and PLANNING.point_free(corner.leg[-1])


@pytest.mark.parametrize(("point", "message"), [
    ((20.2, 2, 3), "outside the boundary (-2, 0, 0)-(20, 5, 6) by 0.2 m, more than the drone's"
                   " half-size 0.07 m"),
    ((4.5, 1, 3), "is inside block 0 (line 2)"),
    ((3.95, 2, 3), "is 0.05 m from block 0 (line 2), closer than the drone's half-size 0.07 m"),
])
def test_unusable_points_are_refused_with_the_reason(point, message):
    with pytest.raises(PlanningError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ends(point)


def iterations(n: int) -> MissionOptions:
    return MissionOptions.of(seed=0, time_budget=None, iterations=n)


def test_missions_from_the_boundary_and_the_floor_fly_with_zero_tolerance():
    m = run_mission(COURSE, iterations(2000), start=(0, 1, 0), goal=(20, 2, 4))
    assert m.status == Status.SUCCESS, m.report.message
    assert m.report.collision is False
    assert any("take-off" in n for n in m.report.notes) and any("x = 20" in n for n in m.report.notes)
    f = m.flight
    assert abs(f.pos[0, 2]) < 1e-9 and np.linalg.norm(f.vel[0]) < 1e-9  # at rest on the floor
    assert np.linalg.norm(f.pos[-1] - [20, 2, 4]) < 0.05
    # Touching allowed on the end legs only: once the drone is in the curve's free space, the
    # judged margin holds to the end (brute force over the flown states).
    inside = World(COURSE, 0.25)
    curve_free = World(COURSE, 0.265).points_free(f.pos)
    first, last = np.flatnonzero(curve_free)[[0, -1]]
    assert inside.points_free(f.pos[first : last + 1]).all()


@pytest.mark.parametrize("x", [3.74, 3.75, 3.76])
def test_a_start_at_exactly_the_margin_is_no_false_collision(x):
    world = parse_text("boundary 0 0 0 10 10 5\nblock 4 0 0 5 6 5\n", "edge.txt")
    for seed in (0, 1):
        m = run_mission(world, MissionOptions.of(seed=seed, time_budget=None, iterations=1500),
                        start=(x, 3, 2), goal=(8, 3, 2))
        assert m.status == Status.SUCCESS, (x, seed, m.report.message)


def test_start_equal_to_goal_hovers():
    m = run_mission(COURSE, iterations(100), start=(1, 1, 1), goal=(1, 1, 1))
    assert m.status == Status.SUCCESS and m.report.path_length_m == 0.0
    assert "start and goal are the same point: the drone hovers there" in m.report.notes
    assert np.abs(m.flight.pos - [1, 1, 1]).max() < 1e-6
    result = solve(PlanningProblem.in_world(PLANNING, (1, 1, 1), (1, 1, 1)), PlannerOptions(time_budget=5.0))
    assert result.ok and result.planning_time_s == 0.0 and result.iterations == 0


def test_a_margin_below_the_half_size_is_planned_at_it_with_a_note():
    m = run_mission(COURSE, MissionOptions.of(margin=0.0, time_budget=None, iterations=1500),
                    start=(1, 1, 1), goal=(18, 4, 5))
    assert m.status == Status.SUCCESS
    assert m.report.margin_m == 0.07 and m.report.planning_margin_m == pytest.approx(0.10)
    assert any("below the drone's half-size 0.07 m" in n for n in m.report.notes)


def test_check_prints_what_fly_does(tmp_path):
    path = tmp_path / "course.txt"
    path.write_text("boundary -2 0 0 20 5 6\nblock 4 0 0 5 3 6\nstart 0 1 0\ngoal 20 2 4\n")
    done = subprocess.run([sys.executable, "-m", "qnav_core.cli", "check", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().split("\n")
    assert lines[1] == "start (0, 1, 0) on the floor: take-off to 0.31 m above it"
    assert lines[2].startswith("goal (20, 2, 4) on the boundary face x = 20, inside the 0.28 m"
                               " margin: enters it")
    out = tmp_path / "out"
    fly = subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly", str(path), "--iterations",
                          "2000", "--out", str(out), "--no-plots"], capture_output=True, text=True,
                         timeout=120)
    assert fly.returncode == 0, fly.stderr
    notes = json.loads((out / "report.json").read_text())["notes"]
    assert lines[1] in notes and lines[2] in notes


def test_strict_refuses_what_would_be_a_note(tmp_path):
    path = tmp_path / "swapped.txt"
    path.write_text("boundary 0 0 0 10 10 5\nblock 6 4 0 4 6 5\nstart 1 1 1\ngoal 9 9 1\n")
    ok = subprocess.run([sys.executable, "-m", "qnav_core.cli", "check", str(path)],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "read as the box its two corners span" in ok.stdout
    strict = subprocess.run([sys.executable, "-m", "qnav_core.cli", "check", str(path), "--strict"],
                            capture_output=True, text=True, timeout=60)
    assert strict.returncode == 2 and strict.stderr.count("\n") == 1
    assert "swapped.txt:2: block: xmin 6 > xmax 4" in strict.stderr


ROOM = parse_text("boundary 0 0 0 5 5 2.5\n", "room.txt")


@pytest.mark.parametrize("drone", ["tello", "crazyflie"])
def test_floor_to_floor_in_an_empty_room_stops_at_the_top_of_each_climb(drone):
    """Take off, fly across an empty room, land (the first thing a swarm does). The
    minimum-snap curve through the climb's corner rippled 10 cm up and down along a cruise that
    lies 6 cm above the floor's margin, and the flight dipped into it (collision at 1.6 s, both
    drones). With a rest at the top of each climb, the cruise between two rests through
    collinear waypoints is straight (each axis is a scalar rest-to-rest problem, the same up to
    scale): every sampled point of it lies on the line between the two tops."""
    m = run_mission(ROOM, MissionOptions.of(seed=0, time_budget=None, iterations=800,
                                            drone=drone), start=(1.5, 1.5, 0), goal=(3.5, 3.5, 0))
    assert m.status == Status.SUCCESS, m.report.message
    traj = m.trajectory
    stops = m.plan.rest_stops
    assert stops == (1, len(m.plan.waypoints) - 2)
    tops = m.plan.waypoints[list(stops)]
    at_tops = [float(traj.knots[np.flatnonzero(np.all(traj.waypoints == top, axis=1))[0]])
               for top in tops]
    assert np.abs(traj.evaluate(np.array(at_tops)).vel).max() < 1e-9  # at rest there
    cruise = traj.evaluate(np.linspace(at_tops[0], at_tops[1], 400)).pos
    along = tops[1] - tops[0]
    off_line = np.cross(cruise - tops[0], along / np.linalg.norm(along))
    assert np.abs(off_line).max() < 1e-6
    # Brute force over the flown states: once the drone has left the climb's margin, it stays
    # out of the judged margin until it enters the landing's.
    judged = World(ROOM, m.report.margin_m)
    curve_free = World(ROOM, m.report.curve_margin_m).points_free(m.flight.pos)
    first, last = np.flatnonzero(curve_free)[[0, -1]]
    assert judged.points_free(m.flight.pos[first:last + 1]).all()
