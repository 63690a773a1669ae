"""The compiled planners against their plain twins: RRT-Connect's two trees and RRT*'s refined
tree, node for node, for the same seed (``planning/kernel.py``), and the twins wherever the
kernel cannot or should not run.

Each comparison runs the twin (``QNAV_JIT=0``) and the kernel (``QNAV_JIT=1``, compiled in this
process the first time: 20-30 s) from generators of the same seed, and also checks that both
leave the generator in the same state, so that the informed planner's refinement, which draws
next, is unchanged too."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest

if importlib.util.find_spec("numba") is None:  # never under CI, which installs the fast extra
    if os.environ.get("CI"):
        raise RuntimeError("CI installs the fast extra (numba)")
    pytest.skip("numba is not installed", allow_module_level=True)

from qnav_core.planning import PlannerOptions, PlanningProblem, compiled, kernel, sampling  # noqa: E402, I001
from qnav_core.planning import rrt_star as refinement  # noqa: E402
from qnav_core.planning.rrt_connect import RESTART_AFTER, rrt_connect  # noqa: E402
from qnav_core.world.maps import Map, read_map  # noqa: E402
from qnav_core.world.space import World  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MAPS = ROOT / "maps"
REAL = ROOT / "tests" / "data" / "real_maps"


def _search(monkeypatch, jit: str, world, a, b, options, seed: int):
    monkeypatch.setenv("QNAV_JIT", jit)
    rng = np.random.default_rng(seed)
    record = rrt_connect(world, a, b, options, rng)
    return record, rng.random(4)


def _problem(path: Path, start=None, goal=None):
    m = read_map(path)
    start = m.start if start is None else np.asarray(start, dtype=float)
    goal = m.goal if goal is None else np.asarray(goal, dtype=float)
    problem = PlanningProblem.in_world(World(m), start, goal)
    return problem.world, problem.endpoints[0].plan_point, problem.endpoints[1].plan_point


def assert_same_search(monkeypatch, world, a, b, options, seed):
    plain, after_plain = _search(monkeypatch, "0", world, a, b, options, seed)
    fast, after_fast = _search(monkeypatch, "1", world, a, b, options, seed)
    assert fast.iterations == plain.iterations
    assert fast.stop == plain.stop
    np.testing.assert_array_equal(fast.tree_nodes, plain.tree_nodes)
    np.testing.assert_array_equal(fast.tree_parents, plain.tree_parents)
    assert (fast.path is None) == (plain.path is None)
    if plain.path is not None:
        np.testing.assert_array_equal(fast.path, plain.path)
    np.testing.assert_array_equal(after_fast, after_plain)
    return plain


ITERATIONS = PlannerOptions(planner="rrtconnect", time_budget=None, max_iterations=20_000)


@pytest.mark.parametrize("name", ["forest", "window", "slalom", "city", "building"])
def test_the_kernel_grows_the_twins_trees_on_the_bundled_maps(monkeypatch, name):
    world, a, b = _problem(MAPS / f"{name}.txt")
    for seed in range(3):
        plain = assert_same_search(monkeypatch, world, a, b, ITERATIONS, seed)
        assert plain.path is not None


def test_the_kernel_grows_the_twins_trees_past_a_thousand_nodes(monkeypatch):
    """The course's maze: trees of 2,000-3,600 nodes with restarts, where the twin's nearest
    neighbours come from a KD-tree (and passages lay points twice: ties)."""
    world, a, b = _problem(REAL / "ece276b_maze.txt", [0.0, 0.0, 1.0], [12.0, 12.0, 5.0])
    plain = assert_same_search(monkeypatch, world, a, b, ITERATIONS, 0)
    assert len(plain.tree_nodes) > 1024 and plain.iterations > RESTART_AFTER


def test_the_kernel_stops_at_the_iteration_budget_as_the_twin(monkeypatch):
    world, a, b = _problem(REAL / "ece276b_maze.txt", [0.0, 0.0, 1.0], [12.0, 12.0, 5.0])
    options = PlannerOptions(planner="rrtconnect", time_budget=None, max_iterations=300)
    plain = assert_same_search(monkeypatch, world, a, b, options, 1)
    assert plain.path is None and plain.iterations == 300


@pytest.mark.parametrize("seed", range(4))
def test_the_kernel_grows_the_twins_trees_among_random_blocks(monkeypatch, seed):
    """Random rooms: blocks that cross the boundary, that have no volume inside it (no
    bridges), that touch; a margin of 0 and one of 0.3."""
    rng = np.random.default_rng(100 + seed)
    lo = rng.uniform(-1.0, 9.0, size=(12, 3))
    blocks = np.c_[lo, lo + rng.uniform(0.2, 3.0, size=(12, 3))]
    m = Map(np.array([0, 0, 0, 10.0, 10, 6]), blocks, np.full((12, 3), 100.0))
    world = World(m, [0.0, 0.3][seed % 2])
    candidates = rng.uniform([0, 0, 0], [10, 10, 6], size=(400, 3))
    points = candidates[world.points_free(candidates)]
    assert len(points) >= 2
    options = PlannerOptions(planner="rrtconnect", time_budget=None, max_iterations=3000)
    assert_same_search(monkeypatch, world, points[0], points[-1], options, seed)


def test_the_twin_searches_where_numba_is_not_imported_yet(monkeypatch):
    """``auto``: importing numba for one search would cost more than the search."""
    monkeypatch.delenv("QNAV_JIT", raising=False)
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    assert compiled.kernel() is None
    monkeypatch.setenv("QNAV_JIT", "0")
    assert compiled.kernel() is None


def test_the_kernel_repeats_the_twins_constants():
    from qnav_core.world import space

    assert kernel.BATCH == sampling.BATCH
    assert kernel.EPS == refinement._EPS
    assert kernel.SCREEN_ALL_BLOCKS == space._SCALAR_ALL_BOXES
    assert kernel.GRID_MAX_CELLS == space._SCALAR_MAX_CELLS
    ends = (kernel.SOLVED, kernel.BUDGET_STOP, kernel.ITERATIONS_STOP, kernel.CONVERGED,
            kernel.STALLED)
    assert len(set(ends)) == len(ends)


def test_a_time_budget_ends_the_kernels_search(monkeypatch):
    """The kernel asks the caller's budget between iterations: a search for a goal behind a
    wall across the whole room stops at its time budget."""
    m = Map(np.array([0, 0, 0, 10.0, 10, 4]), np.array([[4.0, -1, -1, 5, 11, 5]]),
            np.full((1, 3), 100.0))
    world = World(m, 0.1)
    monkeypatch.setenv("QNAV_JIT", "1")
    warm_up = PlannerOptions(planner="rrtconnect", time_budget=None, max_iterations=10)
    rrt_connect(world, [1.0, 1, 1], [9.0, 9, 3], warm_up, np.random.default_rng(0))
    options = PlannerOptions(planner="rrtconnect", time_budget=0.05)
    record = rrt_connect(world, [1.0, 1, 1], [9.0, 9, 3], options, np.random.default_rng(3))
    assert record.path is None and record.stop == "budget"
    assert 0.05 <= record.time_s < 0.5 and record.iterations > 100


def _refine(monkeypatch, jit: str, world, a, b, options, seed: int, informed: bool, hint=None):
    monkeypatch.setenv("QNAV_JIT", jit)
    rng = np.random.default_rng(seed)
    record = refinement.rrt_star(world, a, b, options, rng, informed=informed, hint=hint)
    return record, rng.random(4)


def assert_same_refinement(monkeypatch, world, a, b, options, seed, informed=True, hint=None):
    """The same tree, path, iterations, stop rule and cost history (but its clock times)."""
    plain, after_plain = _refine(monkeypatch, "0", world, a, b, options, seed, informed, hint)
    fast, after_fast = _refine(monkeypatch, "1", world, a, b, options, seed, informed, hint)
    assert (fast.iterations, fast.stop) == (plain.iterations, plain.stop)
    np.testing.assert_array_equal(fast.tree_nodes, plain.tree_nodes)
    np.testing.assert_array_equal(fast.tree_parents, plain.tree_parents)
    np.testing.assert_array_equal(fast.path, plain.path)
    assert [h[1:] for h in fast.cost_history] == [h[1:] for h in plain.cost_history]
    assert (fast.time_to_first_s is None) == (plain.time_to_first_s is None)
    np.testing.assert_array_equal(after_fast, after_plain)
    return plain


@pytest.mark.parametrize("name", ["forest", "window", "city", "building"])
def test_the_compiled_refinement_grows_the_twins_tree(monkeypatch, name):
    """Informed RRT* for 3,000 iterations: RRT-Connect's first solution entered node by node,
    rewiring, the informed spheroid's batches, and (on the building) a stall of the cost."""
    world, a, b = _problem(MAPS / f"{name}.txt")
    options = PlannerOptions(time_budget=None, max_iterations=3000)
    for seed in range(2):
        plain = assert_same_refinement(monkeypatch, world, a, b, options, seed)
        assert plain.path is not None and len(plain.cost_history) > 1


def test_the_compiled_refinement_stops_where_the_twin_stalls(monkeypatch):
    """The course's single cube: the stall rule ends the search before its 20,000 iterations."""
    world, a, b = _problem(REAL / "ece276b_single_cube.txt", [2.3, 2.3, 1.3], [7.0, 7.0, 5.5])
    options = PlannerOptions(time_budget=None, max_iterations=20_000)
    plain = assert_same_refinement(monkeypatch, world, a, b, options, 0)
    assert plain.stop in ("stalled", "converged") and plain.iterations < 20_000


def test_a_search_from_a_hint_grows_the_twins_tree_and_stalls_sooner(monkeypatch):
    """The forest from a hint (an earlier refined path, its start moved): both codes enter it,
    refine alike and stop at the hint's shorter stall wait, long before the plain one's."""
    from qnav_core.planning.rrt_star import HINT_STALL_ITERATIONS, STALL_ITERATIONS

    world, a, b = _problem(MAPS / "forest.txt")
    options = PlannerOptions(time_budget=None, max_iterations=20_000)
    earlier = assert_same_refinement(monkeypatch, world, a, b, options, 0)
    start = np.asarray(a, dtype=float) + [0.3, 0.0, 0.0]
    hint = np.vstack([start, earlier.path[1:]])
    assert world.path_free(hint)
    plain = assert_same_refinement(monkeypatch, world, start, b, options, 1, hint=hint)
    assert plain.stop == "stalled"
    assert plain.iterations < HINT_STALL_ITERATIONS + STALL_ITERATIONS // 2


def test_plain_rrt_star_compiled_grows_the_twins_tree(monkeypatch):
    """RRT* without the informed sampler or a first solution: the goal bias, bridges."""
    world, a, b = _problem(MAPS / "forest.txt")
    options = PlannerOptions(planner="rrtstar", time_budget=None, max_iterations=2500)
    plain = assert_same_refinement(monkeypatch, world, a, b, options, 3, informed=False)
    assert plain.path is not None


def test_radius_queries_past_the_scan_are_the_scans_answer():
    """Past ``BRUTE_NEAREST`` points the KD-tree's ball is filtered by the scan's own sums, so
    that a point on the sphere is in or out as the compiled refinement decides."""
    from qnav_core.planning.neighbors import NearestNeighbors

    rng = np.random.default_rng(5)
    neighbours = NearestNeighbors()
    points = np.round(rng.uniform(0, 4, size=(3000, 3)), 1)  # a grid: many exact distances
    for p in points:
        neighbours.add(p)
    for q in np.round(rng.uniform(0, 4, size=(200, 3)), 1):
        r = float(rng.choice([0.1, 0.2, 0.3, 0.5]))
        d = points - q
        scan = (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) + d[:, 2] * d[:, 2]
        assert neighbours.within(q, r).tolist() == np.flatnonzero(scan <= r * r).tolist()
        assert neighbours.nearest(q) == int(np.argmin(scan))


def test_a_mission_loads_the_kernels_only_where_its_flight_will_load_numba(monkeypatch):
    """Before planning, a mission loads numba (and with it the compiled planners) only where
    even a straight flight at full speed would outlast numba's import on the plain loop
    (``jit.pays``): the city's 160 m, not a 5 m hop."""
    from qnav_core.flight import jit
    from qnav_core.mission import run
    from qnav_core.mission.options import MissionOptions

    calls = []
    monkeypatch.setattr(run, "preload_kernels", lambda: calls.append(True))
    monkeypatch.delenv("QNAV_JIT", raising=False)
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    options = MissionOptions()
    v_max = options.trajectory.limits.v_max
    run.load_kernels_for_a_long_flight(np.zeros(3), np.array([5.0, 0, 0]), options)
    assert calls == [] and not jit.pays(5.0 / v_max * 500)
    run.load_kernels_for_a_long_flight(np.zeros(3), np.array([160.0, 0, 0]), options)
    assert calls == [True] and jit.pays(160.0 / v_max * 500)
    monkeypatch.setenv("QNAV_JIT", "0")
    run.load_kernels_for_a_long_flight(np.zeros(3), np.array([160.0, 0, 0]), options)
    assert calls == [True]
