"""The planner's fast paths and stop rules against independent references: the deferred RRT*
radius gives the gamma and the generator state that computing it at once gives; the lazy
samplers, the passages, the lazily built nearest-neighbour tree and the segment screens give
exactly what the code they replaced gave (kept here as plain twins); a free straight line is
the path at once; the informed planner stops when done (the straight line: converged long
before its budget; a stall counted in iterations, so reproducible), with paths as short as
before against the grid reference, and says which stop ended it."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from qnav_core.base.resources import maps_dir
from qnav_core.planning import PlannerOptions, PlanningProblem, solve
from qnav_core.planning.common import DeferredGamma, Stop, rrt_star_gamma
from qnav_core.planning.rrt_star import (
    CONVERGED_FRACTION,
    STALL_CAP_ITERATIONS,
    STALL_ITERATIONS,
    Done,
)
from qnav_core.world.maps import Map, parse_text, read_map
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
    # A late drop waits as long again as the search had run before it...
    late = Done([0, 0, 0], [c_min, 0, 0])
    late.stop(10, 20.0)
    late.stop(3000, 15.0)
    assert late.stop(3000 + STALL_ITERATIONS, 15.0) is None
    assert late.stop(5999, 15.0) is None and late.stop(6000, 15.0) == Stop.STALLED
    # ... but never longer than the cap.
    capped = Done([0, 0, 0], [c_min, 0, 0])
    capped.stop(10, 20.0)
    capped.stop(10_000, 15.0)
    assert capped.stop(10_000 + STALL_CAP_ITERATIONS - 1, 15.0) is None
    assert capped.stop(10_000 + STALL_CAP_ITERATIONS, 15.0) == Stop.STALLED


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


# ------------------------------------------------------------ fast paths against plain twins
# The twins below are the code these fast paths replaced, kept here as the references: the
# planner's trees depend on every sample, every nearest node and every segment answer, so the
# fast paths must give exactly these (and the same generator draws).


def _reference_samples(world: World, rng: np.random.Generator, count: int,
                       bridge_fraction: float = 0.1) -> list:
    """The sampler as it was: every batch tested whole, ``rng.uniform`` and ``rng.choice``."""
    from qnav_core.planning.sampling import BATCH

    uniform, bridge, out = [], [], []
    fraction = bridge_fraction if world.n_blocks else 0.0
    sigma = max(2.0 * world.margin, 0.2)
    while len(out) < count:
        gap = None
        if fraction and rng.random() < fraction:
            if not bridge:
                lo = np.maximum(world.lo, world.map.boundary[:3])
                hi = np.minimum(world.hi, world.map.boundary[3:])
                volume = np.prod(np.maximum(hi - lo, 0.0), axis=1)
                for _ in range(20):
                    box = rng.choice(len(volume), size=4 * BATCH, p=volume / volume.sum())
                    a = lo[box] + rng.random((4 * BATCH, 3)) * (hi[box] - lo[box])
                    b = a + rng.normal(scale=sigma, size=a.shape)
                    mid = 0.5 * (a + b)
                    keep = ~world.points_free(a) & ~world.points_free(b) & world.points_free(mid)
                    bridge = list(zip(mid[keep].tolist(), (b - a)[keep].tolist()))
                    if bridge:
                        break
                else:
                    fraction = 0.0
            if bridge:
                point, gap = bridge.pop()
                out.append((point, gap))
                continue
        while not uniform:
            p = rng.uniform(world.bound_lo, world.bound_hi, size=(BATCH, 3))
            uniform = p[world.points_free(p)].tolist()
        out.append((uniform.pop(), gap))
    return out


@pytest.mark.parametrize("name", ["window", "forest", "city"])
def test_the_lazy_sampler_hands_out_the_whole_batch_tests_samples(name):
    from qnav_core.planning.sampling import FreeSampler

    world = load(name)
    reference = _reference_samples(world, np.random.default_rng(11), 700, bridge_fraction=0.3)
    rng = np.random.default_rng(11)
    sampler = FreeSampler(world, rng, 0.3)
    fast = [(sampler.sample(), sampler.last_gap) for _ in range(700)]
    assert fast == reference
    assert any(gap is not None for _, gap in fast)


def _reference_passages(world: World, point, gap) -> list:
    """``FreeSampler.passages`` as it was: each ray tested whole, in arrays."""
    from qnav_core.planning.sampling import PASSAGE_REACH

    p = np.asarray(point, dtype=float)
    step = max(0.02, 0.25 * world.margin)
    offsets = np.arange(1, int(PASSAGE_REACH / step) + 1) * step
    out = []
    for axis in np.argsort(np.abs(gap))[:2]:
        u = np.zeros(3)
        u[axis] = 1.0
        ends = []
        for sign in (1.0, -1.0):
            free = world.points_free(p + sign * offsets[:, None] * u)
            run = int(np.argmin(free)) if not free.all() else len(free)
            ends.append(p + sign * offsets[run - 1] * u if run > 0 else None)
        if ends[0] is None or ends[1] is None or not world.segment_free(ends[0], ends[1]):
            continue
        out.append([ends[0].tolist(), p.tolist(), ends[1].tolist()])
    return out


@pytest.mark.parametrize("name", ["window", "corridor", "maze"])
def test_passages_are_the_whole_ray_tests(name):
    from qnav_core.planning.sampling import FreeSampler

    world = load(name)
    sampler = FreeSampler(world, np.random.default_rng(5), 1.0)
    found = 0
    for _ in range(300):
        point = sampler.sample()
        if sampler.last_gap is not None:
            fast = sampler.passages(point, sampler.last_gap)
            assert fast == _reference_passages(world, point, sampler.last_gap)
            found += len(fast)
    assert found > 10


class _EagerNeighbors:
    """The nearest-neighbour structure as it was: the tree rebuilt in ``add``, every nearest
    query through it and the buffer."""

    def __init__(self):
        from scipy.spatial import cKDTree

        self.kd, self.points, self.tree, self.tree_n = cKDTree, [], None, 0

    def add(self, point) -> None:
        self.points.append(np.asarray(point, dtype=float))
        n = len(self.points)
        if n - self.tree_n > max(64, 4.0 * self.tree_n**0.5):
            self.tree, self.tree_n = self.kd(np.array(self.points)), n

    def nearest(self, q) -> int:
        best, best_d2 = -1, np.inf
        if self.tree is not None:
            d, best = self.tree.query(q)
            best_d2 = d * d
        if len(self.points) > self.tree_n:
            buffer = np.array(self.points[self.tree_n:]) - q
            d2 = np.einsum("ij,ij->i", buffer, buffer)
            k = int(np.argmin(d2))
            if d2[k] < best_d2:
                best = self.tree_n + k
        return int(best)

    def within(self, q, radius: float) -> list:
        found = list(self.tree.query_ball_point(q, radius)) if self.tree is not None else []
        if len(self.points) > self.tree_n:
            buffer = np.array(self.points[self.tree_n:]) - q
            d2 = np.einsum("ij,ij->i", buffer, buffer)
            found += (np.flatnonzero(d2 <= radius * radius) + self.tree_n).tolist()
        return found


def test_nearest_neighbours_answer_as_the_eager_structure_did_repeats_included():
    """The same nearest point as the eager structure; where a point stored twice ties, the
    older of the two up to ``BRUTE_NEAREST`` points (the compiled RRT-Connect's rule)."""
    from qnav_core.planning.neighbors import BRUTE_NEAREST, NearestNeighbors

    rng = np.random.default_rng(2)
    fast, eager = NearestNeighbors(capacity=8), _EagerNeighbors()
    points = rng.uniform(0, 10, size=(2500, 3))
    for i, p in enumerate(points):
        if i % 50 == 7:  # a point stored twice, as where passages meet
            p = points[rng.integers(i)]
        fast.add(p)
        eager.add(p)
        if i % 13 == 0:
            for q in (rng.uniform(0, 10, size=3), p + 1e-3):
                got, want = fast.nearest(q), eager.nearest(q)
                stored = np.array(eager.points)
                assert (stored[got] == stored[want]).all()
                if len(stored) <= BRUTE_NEAREST:
                    assert got == int(np.flatnonzero((stored == stored[want]).all(axis=1))[0])
                assert fast.within(q, 1.2).tolist() == sorted(eager.within(q, 1.2))


@pytest.mark.parametrize("n_blocks", [5, 20, 32])
def test_segment_and_point_screens_on_few_blocks_equal_the_exact_test(n_blocks):
    """Up to 32 blocks the scalar paths screen every block by bounding box; small batches of
    points test every pair; segments over many cells screen every block at once."""
    rng = np.random.default_rng(n_blocks)
    lo = rng.uniform(-1.0, 12.0, size=(n_blocks, 3))
    blocks = np.c_[lo, lo + rng.uniform(0.05, 3.0, size=(n_blocks, 3))]
    m = Map(np.array([0, 0, 0, 12.0, 12, 12]), blocks, np.full((n_blocks, 3), 100.0))
    world, exact = World(m, 0.1), World(m, 0.1, broad_phase=False)
    a = rng.uniform(-0.5, 12.5, size=(3000, 3))
    b = a + rng.normal(size=(3000, 3)) * rng.choice([0.05, 0.6, 4.0, 15.0], size=(3000, 1))
    truth = exact.segments_free(a, b)
    assert 0.1 < truth.mean() < 0.9
    assert [world.segment_free(p, q) for p, q in zip(a, b)] == truth.tolist()
    assert [world.segment_free(p.tolist(), q.tolist()) for p, q in zip(a, b)] == truth.tolist()
    faces = world.lo + (world.hi - world.lo) * rng.integers(0, 2, size=(n_blocks, 3))
    starts = faces + rng.normal(size=(n_blocks, 3))
    assert ([world.segment_free(p, q) for p, q in zip(starts, faces)]
            == exact.segments_free(starts, faces).tolist())
    assert [world.point_free(p) for p in a] == exact.points_free(a).tolist()
    for size in (1, 8, 60):
        assert np.array_equal(world.points_free(a[:size]), exact.points_free(a[:size]))
