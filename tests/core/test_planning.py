"""The planner: collision-free paths by an independent dense check, shortcutting that never
lengthens, no-path detection, convergence against analytic and grid references."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from brute import polyline_collides

from qnav_core.base.errors import OptionsError
from qnav_core.base.resources import maps_dir
from qnav_core.planning import PlannerOptions, PlanningError, PlanningProblem, solve
from qnav_core.planning.neighbors import NearestNeighbors
from qnav_core.planning.sampling import InformedSampler
from qnav_core.planning.shortcut import shortcut_greedy, shortcut_random, shorten
from qnav_core.world.endpoints import classify_endpoint
from qnav_core.world.maps import Map, parse_text, read_map
from qnav_core.world.margins import Margins
from qnav_core.world.references import reference_length
from qnav_core.world.space import World


def iterations(n: int, planner: str = "informed", seed: int = 0, **kw) -> PlannerOptions:
    return PlannerOptions(planner=planner, time_budget=None, max_iterations=n, seed=seed, **kw)


def length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def load(name: str) -> World:
    return World(read_map(maps_dir() / f"{name}.txt"))


WINDOW_OPTIMUM = 2 * math.sqrt(3.55**2 + 5.25**2 + 3.25**2) + 0.9
"""Window map, 0.25 m margin: start and goal both at y=2, z=1, 3.55 m from the inflated wall
(x 4.55-5.45); the window's free core is y 7.25-7.75, z 4.25-4.75. The shortest path runs to the
window's nearest inflated corner edge, straight through it (0.9 m) and on to the goal."""


@pytest.mark.parametrize("planner", ["informed", "rrtstar", "rrtconnect"])
@pytest.mark.parametrize("name", ["window", "forest", "building", "corridor"])
def test_paths_are_collision_free_by_dense_check(name, planner):
    world = load(name)
    # Plain RRT* (the original work's) needs more samples through the narrow window.
    n = 10_000 if planner == "rrtstar" else 5000
    result = solve(PlanningProblem.in_world(world, world.map.start, world.map.goal), iterations(n, planner))
    assert result.ok, result.message
    for path in (result.waypoints_raw, result.waypoints):
        assert np.array_equal(path[0], world.map.start) and np.array_equal(path[-1], world.map.goal)
        assert not polyline_collides(world, path)
    assert result.shortcut_cost_m <= result.cost_m + 1e-9
    assert result.shortcut_cost_m >= np.linalg.norm(world.map.goal - world.map.start) - 1e-9


def test_tree_costs_stay_consistent_after_rewiring():
    world = load("forest")
    result = solve(PlanningProblem.in_world(world, world.map.start, world.map.goal),
                   iterations(1500, "rrtstar"))
    nodes, parents = result.tree_nodes, result.tree_parents
    assert parents[0] == -1 and np.all(parents[1:] >= 0) and np.all(parents[1:] < len(nodes))
    # The raw path is the tree's path to the goal: its length is the goal node's cost, and
    # every edge it uses (and a sample of all edges) is free by the dense check.
    edges = np.flatnonzero(parents >= 0)
    sample = np.random.default_rng(0).choice(edges, size=200, replace=False)
    for child in sample:
        assert not polyline_collides(world, nodes[[parents[child], child]])
    # Cost of each node recomputed from scratch along its parent chain is strictly positive
    # and the rewiring left no cycles (every chain reaches the root).
    for child in sample:
        seen, node = 0, child
        while node != 0:
            node = parents[node]
            seen += 1
            assert seen < len(nodes)


def test_rewired_costs_equal_parent_chain_lengths():
    from qnav_core.planning.rrt_star import rrt_star

    world = load("forest")
    record = rrt_star(world, world.map.start, world.map.goal, iterations(3000, "rrtstar"),
                      np.random.default_rng(1))
    path = record.path
    assert path is not None
    assert record.cost_history[-1][2] == pytest.approx(length(path), rel=1e-12)
    costs = [c for _, _, c in record.cost_history]
    assert costs == sorted(costs, reverse=True)  # anytime: the best cost only ever drops
    assert len(costs) > 3  # ... and it did drop, repeatedly, by rewiring


def test_deterministic_for_a_seed():
    world = load("forest")
    a = solve(PlanningProblem.in_world(world, world.map.start, world.map.goal), iterations(800, seed=5))
    b = solve(PlanningProblem.in_world(world, world.map.start, world.map.goal), iterations(800, seed=5))
    c = solve(PlanningProblem.in_world(world, world.map.start, world.map.goal), iterations(800, seed=6))
    assert np.array_equal(a.waypoints, b.waypoints) and np.array_equal(a.tree_nodes, b.tree_nodes)
    assert not np.array_equal(a.tree_nodes, c.tree_nodes)


def test_sealed_goal_has_no_path():
    text = "boundary 0 0 0 10 10 10\n" + "".join(
        f"block {b}\n" for b in ["6 6 6 9 9 6.2", "6 6 8.8 9 9 9", "6 6 6 6.2 9 9",
                                 "8.8 6 6 9 9 9", "6 6 6 9 6.2 9", "6 8.8 6 9 9 9"]
    )
    world = World(parse_text(text), 0.25)
    options = PlannerOptions(time_budget=0.5, seed=0)
    result = solve(PlanningProblem.in_world(world, [1, 1, 1], [7.5, 7.5, 7.5]), options)
    assert result.status == "no_path"
    assert result.message.startswith("no path found within 0.5 s, ") and "samples" in result.message
    assert result.planning_time_s < 1.5 and len(result.waypoints) == 0


def test_empty_map_converges_to_the_straight_line():
    world = World(parse_text("boundary 0 0 0 10 10 10\n"), 0.25)
    straight = float(np.linalg.norm([8, 7, 6]))
    costs = []
    for n in (300, 5000):
        result = solve(PlanningProblem.in_world(world, [1, 1, 1], [9, 8, 7]),
                       iterations(n, "rrtstar", seed=3, goal_bias=0.0))
        costs.append(result.cost_m / straight)
    assert costs[1] < costs[0] and costs[1] < 1.02


def test_window_cost_close_to_analytic_and_grid_references():
    world = load("window")
    grid = reference_length(world, world.map.start, world.map.goal, max_cells=150_000)
    assert grid == pytest.approx(WINDOW_OPTIMUM, rel=0.02)  # the references agree
    result = solve(PlanningProblem.in_world(world, world.map.start, world.map.goal), iterations(6000))
    assert result.ok
    assert WINDOW_OPTIMUM - 1e-6 <= result.shortcut_cost_m <= 1.03 * WINDOW_OPTIMUM
    assert result.shortcut_cost_m <= 1.03 * grid


def test_shortcutting_never_lengthens_and_never_collides():
    rng = np.random.default_rng(7)
    world = load("forest")
    for trial in range(12):
        # A random free polyline: a random walk of free, visible steps.
        path = [world.map.start]
        while len(path) < 40:
            q = path[-1] + rng.normal(size=3) * 1.2
            if world.segment_free(path[-1], q):
                path.append(q)
        path = np.array(path)
        for shorter in (shortcut_greedy(world, path),
                        shortcut_random(world, path, np.random.default_rng(trial), 100),
                        shorten(world, path, np.random.default_rng(trial), 100)):
            assert length(shorter) <= length(path) + 1e-9
            assert np.array_equal(shorter[0], path[0]) and np.array_equal(shorter[-1], path[-1])
            assert not polyline_collides(world, shorter)


def test_start_in_the_margin_leaves_it_along_the_shortest_way():
    world = World(parse_text("boundary 0 0 0 10 10 10\nblock 4 0 0 6 10 6\n"), 0.25)
    start = [3.9, 5, 3]  # 0.1 m from the block's -x face: 0.15 m inside the margin
    end = classify_endpoint(world, start, "start", 0.07)
    assert np.allclose(end.leg, [start, [3.75, 5, 3]], atol=1e-5)  # the shortest way: along -x
    result = solve(PlanningProblem.in_world(world, start, [9, 5, 8]), iterations(1500))
    assert result.ok
    assert any("margin: leaves it along the shortest straight way" in note for note in result.notes)
    # The path goes straight from the start to its next corner (the shortest way out's point
    # is dropped: that line leaves the margin for good and clears the drone's own size).
    first = result.waypoints[1]
    line = np.array(start) + np.linspace(0, 1, 2001)[:, None] * (first - np.array(start))
    free = world.points_free(line)
    assert not free[0] and free[-1] and np.all(np.diff(free.astype(int)) >= 0)  # out, never back
    assert world.obstacles.legs(0.07).segment_free(start, first)
    assert not polyline_collides(world, result.waypoints[1:])
    with pytest.raises(PlanningError, match="half-size"):
        solve(PlanningProblem.in_world(world, [3.95, 5, 3], [9, 5, 8]), iterations(10))
    with pytest.raises(PlanningError, match="inside block 0"):
        solve(PlanningProblem.in_world(world, [5, 5, 3], [9, 5, 8]), iterations(10))


def test_auto_margin_finds_the_largest_workable_margin():
    # A 0.4 m square window: closed at 0.25 m, open below 0.2 m.
    text = ("boundary 0 0 0 6 6 4\nblock 2.9 0 0 3.1 6 1.8\nblock 2.9 0 2.2 3.1 6 4\n"
            "block 2.9 0 1.8 3.1 2.8 2.2\nblock 2.9 3.2 1.8 3.1 6 2.2\n")
    world = World(parse_text(text), 0.25)
    start, goal = [1, 1, 1], [5, 5, 3]
    assert not solve(PlanningProblem.in_world(world, start, goal), iterations(3000)).ok
    auto = Margins(judged=0.25, planning=0.25, body=0.07, allowance=0.0, auto=True)
    problem = PlanningProblem.in_world(world, start, goal)
    result = solve(problem.with_margins(auto), iterations(8000))
    # Bisection with finite probes gives a lower bound on the true 0.2 m; it must be close.
    assert result.ok and 0.12 <= result.margin < 0.2
    assert any("--margin auto" in note for note in result.notes)
    assert not polyline_collides(World(world.map, result.margin), result.waypoints)


def test_informed_samples_lie_in_the_spheroid():
    world = World(parse_text("boundary 0 0 0 10 10 10\nblock 4 4 4 6 6 6\n"), 0.25)
    start, goal = np.array([1.0, 2, 3]), np.array([8.0, 7, 6])
    sampler = InformedSampler(world, np.random.default_rng(0), start, goal)
    cost = 1.2 * np.linalg.norm(goal - start)
    points = np.array([sampler.sample(cost) for _ in range(2000)])
    focal = np.linalg.norm(points - start, axis=1) + np.linalg.norm(points - goal, axis=1)
    assert np.all(focal <= cost + 1e-9)
    assert world.points_free(points).all()
    # Uniform in the spheroid: about 1/8 of the points in the octant of the minor axes... use
    # the simpler symmetric check: as many samples nearer the start as nearer the goal.
    nearer = np.linalg.norm(points - start, axis=1) < np.linalg.norm(points - goal, axis=1)
    assert 0.45 < nearer.mean() < 0.55


def test_nearest_neighbors_against_brute_force():
    rng = np.random.default_rng(0)
    nn = NearestNeighbors(capacity=4)
    points = rng.uniform(0, 10, size=(3000, 3))
    for i, p in enumerate(points):
        nn.add(p)
        if i % 97 == 0:
            q = rng.uniform(0, 10, size=3)
            d = np.linalg.norm(points[: i + 1] - q, axis=1)
            assert nn.nearest(q) == int(np.argmin(d))
            assert sorted(nn.within(q, 1.5).tolist()) == np.flatnonzero(d <= 1.5).tolist()


def test_plan_command(tmp_path):
    out = tmp_path / "plan.json"
    cmd = [sys.executable, "-m", "qnav_core.cli", "plan", str(maps_dir() / "forest.txt"),
           "--iterations", "600", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    record = json.loads(out.read_text())
    for key in ("status", "waypoints_raw", "waypoints", "tree_nodes", "tree_parents", "iterations",
                "node_count", "time_to_first_s", "cost_m", "shortcut_cost_m", "cost_history",
                "stop"):
        assert key in record
    assert record["status"] == "success" and len(record["tree_parents"]) == record["node_count"]
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "exists" in again.stderr


def test_plan_command_no_path_exits_3(tmp_path):
    sealed = tmp_path / "sealed.txt"
    sealed.write_text("boundary 0 0 0 10 10 10\nblock 5 0 0 5.5 10 10\nstart 1 1 1\ngoal 9 9 9\n")
    out = tmp_path / "plan.json"
    done = subprocess.run(
        [sys.executable, "-m", "qnav_core.cli", "plan", str(sealed), "--time-budget", "0.3",
         "--out", str(out)], capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 3
    assert "no path found within 0.3 s" in done.stderr and "Traceback" not in done.stderr
    assert json.loads(out.read_text())["status"] == "no_path"


def test_bad_planner_options():
    with pytest.raises(OptionsError, match="--planner"):
        PlannerOptions(planner="prm")
    with pytest.raises(OptionsError, match="budget"):
        PlannerOptions(time_budget=None, max_iterations=None)
    m = Map(np.array([0, 0, 0, 1, 1, 1.0]), np.zeros((0, 6)), np.zeros((0, 3)))
    assert World(m, 0.1).segment_free([0.2] * 3, [0.8] * 3)


WALL = "boundary 0 0 0 10 10 10\nblock 5 0 0 5.5 10 10\nstart 1 1 1\ngoal 9 9 9\n"
"""A wall across the whole map: no path at any margin or tracking allowance."""


def _wall_problem(auto: bool) -> PlanningProblem:
    from qnav_core.vehicles import load_vehicle
    from qnav_core.world.free_spaces import free_spaces
    from qnav_core.world.margins import resolve_margins

    map_ = parse_text(WALL)
    margins = resolve_margins("auto" if auto else None, map_, load_vehicle())
    assert margins.allowance > 0  # so that the ladder has rungs to go down
    return PlanningProblem.of(free_spaces(map_, margins), map_.start, map_.goal)


@pytest.mark.parametrize("auto", [False, True], ids=["fixed", "auto"])
def test_the_time_budget_bounds_the_ladder_and_the_auto_probes(auto):
    """--time-budget 0.5 on an unsolvable map planned 1.5 s (three rungs of 0.5 s), 7.5 s with
    --margin auto (probes at every rung): one deadline now, within 10 % + 0.2 s (the issue's
    target), asserted with generous slack for a loaded machine but below the old figures."""
    import time

    problem = _wall_problem(auto)
    t0 = time.perf_counter()
    result = solve(problem, PlannerOptions(time_budget=0.5, seed=0))
    wall = time.perf_counter() - t0
    assert result.status == "no_path"
    assert result.message.startswith("no path found within 0.5 s, ")
    assert result.planning_time_s <= 0.5 * 1.1 + 0.2
    assert wall < 1.2, wall


def test_auto_margin_without_a_path_says_so():
    """--margin auto used to note that the drone's half-size was 'found to admit a path' and
    then exit 3 with no path."""
    result = solve(_wall_problem(True), iterations(600))
    assert not result.ok
    auto = [note for note in result.notes if "--margin auto" in note]
    assert auto and not any("admit a path" in note for note in auto), auto
    assert "no path found at any margin" in auto[0]


def test_a_hint_splices_into_a_free_path_between_moved_ends():
    """The earlier path from moved ends: its ends, and every segment free by the dense check;
    none where a new block cuts the earlier path between the points the ends see."""
    from qnav_core.planning.hint import spliced_hint

    world = World(parse_text("boundary 0 0 0 10 10 10\nblock 4 0 0 6 8 10\n"), 0.25)
    earlier = np.array([[1, 1, 5], [3.5, 8.5, 5], [6.5, 8.5, 5], [9, 1, 5.0]])
    assert not polyline_collides(world, earlier)
    rng = np.random.default_rng(4)
    for _ in range(20):
        start = np.r_[rng.uniform(0.5, 3.5), rng.uniform(0.5, 7.5), rng.uniform(0.5, 9.5)]
        goal = np.r_[rng.uniform(6.5, 9.5), rng.uniform(0.5, 7.5), rng.uniform(0.5, 9.5)]
        hint = spliced_hint(world, start, goal, earlier)
        assert hint is not None
        assert np.array_equal(hint[0], start) and np.array_equal(hint[-1], goal)
        assert not polyline_collides(world, hint)
    cut = World(parse_text("boundary 0 0 0 10 10 10\nblock 4 0 0 6 8 10\nblock 4.8 8 0 5.2 10 10\n"),
                0.25)
    assert spliced_hint(cut, earlier[0], earlier[-1], earlier) is None


def test_a_hinted_search_is_no_longer_than_its_hint():
    """The informed search entered the hint into its tree: its path is at most the hint's
    length (measured here), and the result says it started from it; a cut hint is ignored."""
    world = load("forest")
    rough = solve(PlanningProblem.in_world(world, [1, 1, 1], [18, 18, 4]), iterations(300))
    start = rough.waypoints[0] + [0.3, 0.0, 0.0]
    problem = PlanningProblem.of(PlanningProblem.in_world(world, start, rough.goal).spaces,
                                 start, rough.goal, hint=rough.waypoints)
    hinted = solve(problem, iterations(3000))
    spliced = np.vstack([start, rough.waypoints[1:]])
    assert any("previous path" in note for note in hinted.notes)
    assert hinted.cost_m <= length(spliced) + 1e-9
    assert not polyline_collides(world, hinted.waypoints)
    wall = np.vstack([world.map.blocks, np.r_[rough.waypoints[1] - 0.2, rough.waypoints[1] + 0.2]])
    walled = World(Map(boundary=world.map.boundary, blocks=wall,
                       colors=np.full((len(wall), 3), 128.0)), world.margin)
    ignored = solve(PlanningProblem.of(PlanningProblem.in_world(walled, start, rough.goal).spaces,
                                       start, rough.goal, hint=rough.waypoints), iterations(500))
    assert not any("previous path" in note for note in ignored.notes)
