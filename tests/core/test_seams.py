"""The seams a contributor extends: a planner given as a function, a controller passed in, the
world built once per map and margin, and errors that are qnav's own (nothing wider is caught)."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pytest

from qnav_core.base.errors import QnavError
from qnav_core.flight.control import CascadedPID
from qnav_core.flight.simulate import simulate
from qnav_core.mission import run as mission_module
from qnav_core.mission.results import Status
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.planning import PlannerOptions, PlanningProblem, solve
from qnav_core.planning.common import SearchRecord
from qnav_core.trajectory.analytic import Helix
from qnav_core.vehicles import load_vehicle
from qnav_core.world import free_spaces
from qnav_core.world.maps import parse_text
from qnav_core.world.space import Obstacles, World

OPEN = parse_text("boundary 0 0 0 10 10 5\nblock 4 4 0 6 6 5\nstart 1 1 1\ngoal 9 1 1\n", "open.txt")


def straight_line(world, start, goal, options, rng, progress=None) -> SearchRecord:
    """A 'planner' that only tries the straight segment: the simplest callable search."""
    path = np.array([start, goal]) if world.segment_free(start, goal) else None
    return SearchRecord(path=path, tree_nodes=np.array([start, goal]),
                        tree_parents=np.array([-1, 0]), iterations=1, time_s=0.0,
                        time_to_first_s=0.0)


def test_a_search_function_is_accepted_in_place_of_a_name():
    world = World(OPEN)
    result = solve(PlanningProblem.in_world(world, OPEN.start, OPEN.goal),
                   PlannerOptions(planner=straight_line))
    assert result.ok and result.planner == "straight_line"
    assert np.array_equal(result.waypoints, [OPEN.start, OPEN.goal])
    # A whole mission flies with it, and the report names it.
    m = run_mission(OPEN, MissionOptions(planner=PlannerOptions(planner=straight_line)))
    assert m.status == Status.SUCCESS, m.report.message
    assert m.report.parameters["planner"] is straight_line or m.plan.planner == "straight_line"


class CountingController:
    """Any object with ``update`` flies: this one wraps the cascade and counts its calls."""

    def __init__(self, vehicle):
        self.inner = CascadedPID(vehicle)
        self.gains = self.inner.gains
        self.calls = 0

    def update(self, t, state, reference):
        self.calls += 1
        return self.inner.update(t, state, reference)


def test_a_controller_passed_in_flies_exactly_as_the_default(monkeypatch):
    # The plain loop for both: a worker that imported numba before (another test's flight)
    # would fly the default compiled, equal to the plain twin to 1e-9 but not bit for bit
    # (tests/core/test_kernel.py holds the twins equal).
    monkeypatch.setenv("QNAV_JIT", "0")
    vehicle = load_vehicle("crazyflie")
    helix = Helix(radius=0.5, turns=0.5)
    default = simulate(helix, vehicle, hold_s=0.2)
    controller = CountingController(vehicle)
    passed = simulate(helix, vehicle, controller=controller, hold_s=0.2)
    assert np.array_equal(default.pos, passed.pos)
    assert controller.calls == len(passed.t) - 1  # once per simulation step


def test_free_space_is_built_once_per_margin(monkeypatch):
    obstacles = Obstacles(OPEN)
    assert obstacles.free_space(0.25) is obstacles.free_space(0.25)
    assert obstacles.free_space(0.07) is not obstacles.free_space(0.25)
    # Every margin's world shares the one clearance index of the raw blocks.
    assert obstacles.free_space(0.07)._raw_index is obstacles.free_space(0.25)._raw_index
    built = []
    original = World.__init__

    def counting(self, map_, margin=None, **kw):
        built.append(margin)
        original(self, map_, margin, **kw)

    monkeypatch.setattr(World, "__init__", counting)
    # A mission on a map this process flew before takes its worlds from ``obstacles_of``: start
    # without any, so that this mission builds each of its own.
    monkeypatch.setattr(free_spaces, "_kept", OrderedDict())
    m = run_mission(OPEN, MissionOptions.of(iterations=300, time_budget=None))
    assert m.status == Status.SUCCESS
    # planning, the trajectory's curve, the judged margin, and the end legs' (the drone's own
    # size): four worlds, each built once
    assert sorted(built) == pytest.approx([0.07, 0.25, 0.265, 0.28]) and len(built) == 4
    assert m.report.margin_m == 0.25 and m.report.planning_margin_m == pytest.approx(0.28)


def test_a_programming_error_is_not_reported_as_bad_input(monkeypatch):
    def broken(*args, **kwargs):
        raise KeyError("a bug")

    monkeypatch.setattr(mission_module, "solve", broken)
    with pytest.raises(KeyError):
        run_mission(OPEN)


def test_qnav_errors_are_not_value_errors():
    from qnav_core.base import errors

    for name in ("MapError", "WorldError", "PlanningError", "TrajectoryError", "ExportError",
                 "OptionsError"):
        cls = getattr(errors, name)
        assert issubclass(cls, QnavError) and not issubclass(cls, ValueError)


@pytest.mark.parametrize(("status", "code"), [("success", 0), ("invalid_input", 2), ("no_path", 3),
                                              ("infeasible", 3), ("collision", 4), ("timeout", 4)])
def test_status_exit_codes_are_the_documented_ones(status, code):
    assert Status(status).exit_code == code
