"""The planner's fast paths against their plain references: the deferred RRT* radius gives the
gamma and the generator state that computing it at once gives."""

from __future__ import annotations

import numpy as np
import pytest

from qnav_core.base.resources import maps_dir
from qnav_core.planning.common import DeferredGamma, rrt_star_gamma
from qnav_core.world.maps import read_map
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
    from qnav_core.planning import PlannerOptions, PlanningProblem, solve
    from qnav_core.world.maps import parse_text

    world = World(parse_text("boundary 0 0 0 10 10 10\nblock 7 7 0 9 9 2\n"), 0.25)
    start, goal = np.array([1.0, 1, 1]), np.array([9.0, 8, 7])
    assert world.segment_free(start, goal)
    for planner in ("rrtconnect",):
        options = PlannerOptions(planner=planner, time_budget=None, max_iterations=50, seed=4)
        result = solve(PlanningProblem.in_world(world, start, goal), options)
        assert result.ok and result.iterations == 0
        assert np.array_equal(result.waypoints, [start, goal])
        assert result.cost_m == pytest.approx(np.linalg.norm(goal - start), rel=1e-12)
