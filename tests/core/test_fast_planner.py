"""The planner's fast paths and stop rules against independent references: the deferred RRT*
radius gives the gamma and the generator state that computing it at once gives; a free
straight line is the path at once; the informed planner stops when done (the straight line:
converged long before its budget; a stall counted in iterations, so reproducible), with
paths as short as before against the grid reference, and says which stop ended it."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from qnav_core.base.resources import maps_dir
from qnav_core.planning import PlannerOptions, PlanningProblem, solve
from qnav_core.planning.common import DeferredGamma, Stop, rrt_star_gamma
from qnav_core.planning.rrt_star import CONVERGED_FRACTION, STALL_ITERATIONS, Done
from qnav_core.world.maps import parse_text, read_map
from qnav_core.world.references import reference_length
from qnav_core.world.space import World


def load(name: str) -> World:
    return World(read_map(maps_dir() / f"{name}.txt"))


@pytest.mark.parametrize("seed", [0, 7])
def test_deferred_gamma_is_the_eager_one_and_leaves_the_generator_as_it_would(seed):
    world = load("forest")
    eager_rng, lazy_rng = np.random.default_rng(seed), np.random.default_rng(seed)
    eager = rrt_star_gamma(world, eager_rng, 1.1)
    deferred = DeferredGamma(world, lazy_rng, 1.1)
    assert deferred.value is None  # nothing computed yet
    assert lazy_rng.bit_generator.state == eager_rng.bit_generator.state
    assert lazy_rng.random(5).tolist() == eager_rng.random(5).tolist()  # the search's draws
    assert deferred() == eager and deferred() == eager


def test_deferred_gamma_computes_at_once_where_it_cannot_skip():
    world = load("window")
    # A buffered 32-bit draw would be dropped by skipping; another bit generator cannot skip.
    for make in (lambda: np.random.default_rng(3), lambda: np.random.Generator(np.random.MT19937(3))):
        eager_rng, lazy_rng = make(), make()
        eager_rng.integers(5)
        lazy_rng.integers(5)
        eager = rrt_star_gamma(world, eager_rng, 1.1)
        deferred = DeferredGamma(world, lazy_rng, 1.1)
        assert deferred.value == eager
        assert lazy_rng.random() == eager_rng.random()


def test_a_free_straight_line_is_the_path_before_any_iteration():
    world = World(parse_text("boundary 0 0 0 10 10 10\nblock 7 7 0 9 9 2\n"), 0.25)
    start, goal = np.array([1.0, 1, 1]), np.array([9.0, 8, 7])
    assert world.segment_free(start, goal)
    for planner in ("rrtconnect", "informed"):
        options = PlannerOptions(planner=planner, time_budget=None, max_iterations=50, seed=4)
        result = solve(PlanningProblem.in_world(world, start, goal), options)
        assert result.ok and result.iterations == 0
        assert np.array_equal(result.waypoints, [start, goal])
        assert result.cost_m == pytest.approx(np.linalg.norm(goal - start), rel=1e-12)
        assert result.stop == (Stop.SOLVED if planner == "rrtconnect" else Stop.CONVERGED)


def test_on_an_empty_map_the_informed_planner_converges_long_before_its_budget():
    world = World(parse_text("boundary 0 0 0 10 10 10\n"), 0.25)
    start, goal = [1.0, 1, 1], [9.0, 8, 7]
    t0 = time.perf_counter()
    result = solve(PlanningProblem.in_world(world, start, goal), PlannerOptions(time_budget=2.0))
    wall = time.perf_counter() - t0
    assert result.ok and result.stop == "converged"
    assert result.shortcut_cost_m == pytest.approx(math.dist(start, goal), rel=1e-12)
    assert wall < 0.5 and result.planning_time_s < 0.1  # of a 2 s budget
    assert result.to_dict()["stop"] == "converged"


def test_the_stop_rules_by_hand():
    c_min = 10.0
    done = Done([0, 0, 0], [c_min, 0, 0])
    assert done.stop(5, (1 + CONVERGED_FRACTION) * c_min) == Stop.CONVERGED
    done = Done([0, 0, 0], [c_min, 0, 0])
    assert done.stop(10, 20.0) is None  # the first solution anchors the stall rule
    # Drops smaller than the fraction do not reset it; they add up until one does.
    assert done.stop(500, 20.0 * (1 - 0.6 * CONVERGED_FRACTION)) is None
    assert done.stop(800, 20.0 * (1 - 1.2 * CONVERGED_FRACTION)) is None  # reset at 800
    assert done.stop(800 + STALL_ITERATIONS - 1, 19.7) is None
    assert done.stop(800 + STALL_ITERATIONS, 19.7) == Stop.STALLED
    # A late drop waits as long again as the search had run before it.
    late = Done([0, 0, 0], [c_min, 0, 0])
    late.stop(10, 20.0)
    late.stop(5000, 15.0)
    assert late.stop(5000 + STALL_ITERATIONS, 15.0) is None
    assert late.stop(9999, 15.0) is None and late.stop(10_000, 15.0) == Stop.STALLED


def test_the_stall_rule_counts_iterations_so_time_budgets_stop_where_iteration_budgets_do():
    world = load("corridor")
    problem = PlanningProblem.in_world(world, world.map.start, world.map.goal)
    by_iterations = solve(problem, PlannerOptions(time_budget=None, max_iterations=20_000, seed=2))
    again = solve(problem, PlannerOptions(time_budget=None, max_iterations=20_000, seed=2))
    assert by_iterations.stop == "stalled" and by_iterations.iterations < 20_000
    assert np.array_equal(by_iterations.tree_nodes, again.tree_nodes)
    assert np.array_equal(by_iterations.waypoints, again.waypoints)
    # With a time budget far beyond the stall, the same iteration ends it: the same tree.
    timed = solve(problem, PlannerOptions(time_budget=600.0, max_iterations=20_000, seed=2))
    assert timed.stop == "stalled" and timed.iterations == by_iterations.iterations
    assert np.array_equal(timed.tree_nodes, by_iterations.tree_nodes)
    assert np.array_equal(timed.tree_parents, by_iterations.tree_parents)


@pytest.mark.parametrize("name", ["window", "forest"])
def test_stopped_paths_stay_close_to_the_grid_reference(name):
    """The stop rules only cut refinement that could not shorten the path by more than a
    percent: the shortened path keeps within 3 % of an independent near-optimal length (the
    bound the planner's tests held before the rules)."""
    world = load(name)
    start, goal = world.map.start, world.map.goal
    grid = reference_length(world, start, goal, max_cells=150_000)
    result = solve(PlanningProblem.in_world(world, start, goal),
                   PlannerOptions(time_budget=None, max_iterations=8000, seed=0))
    assert result.ok and result.stop in ("stalled", "converged", "iterations")
    assert result.shortcut_cost_m <= 1.03 * grid


def test_plan_json_and_report_json_say_which_stop_ended_the_search(tmp_path):
    from qnav_core.mission.run import MissionOptions, run_mission

    path = tmp_path / "open.txt"
    path.write_text("boundary 0 0 0 10 10 10\nblock 4 4 0 6 6 2\nstart 1 1 1\ngoal 9 8 6\n")
    mission = run_mission(path, MissionOptions.of(seed=0, time_budget=1.0))
    report = mission.report.to_dict()
    assert report["status"] == "success" and report["plan_stop"] == "converged"
    assert json.loads(json.dumps(report))["plan_stop"] == "converged"
    assert mission.report.planning_time_s < 0.2  # of its 1 s budget
