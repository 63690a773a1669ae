"""The tree searches' options: one frozen dataclass of settings (flags, help and the add-on's
properties derive from its fields), with the bounds that keep a search's work finite."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..base.errors import OptionsError
from ..base.settings import check_all, setting
from ..world.space import World

MIN_STEP_M = 1e-3
"""Smallest connect step, metres: 1 mm, a tenth of the trajectory's 1 cm collision check and
far below any gap a drone fits through; smaller steps only fill memory with tree nodes."""

MAX_TIME_BUDGET_S = 3600.0
"""Longest planning budget, seconds: an hour, hundreds of times what any bundled map needs."""

MAX_ITERATIONS = 10_000_000
"""Largest iteration budget: minutes of planning on the largest bundled map (without a time
budget, the iterations are the only bound)."""

MAX_SEED = 2**31 - 1
"""Largest seed: numpy's seeds go further (legacy ``np.random.seed`` to 2**32 - 1), but the
Blender add-on's seed is an ``IntProperty``, a signed 32-bit integer."""

def _planner_names() -> tuple[str, ...]:
    # The registry imports the searches, which import none of this at run time (only for types).
    from .registry import PLANNERS

    return tuple(PLANNERS)


@dataclass(frozen=True)
class PlannerOptions:
    """Knobs of the tree searches, with the original work's values where it had them."""

    planner: str | Callable = setting(
        "informed", "--planner", "search algorithm", choices=_planner_names)
    """A name in ``registry.PLANNERS`` (``informed``: RRT* with informed sampling after the
    first solution, the default, as it converges fastest on every bundled map; ``rrtstar``;
    ``rrtconnect``), or a search function with the registry's signature."""
    step: float = setting(0.6, "--step", "connect step", unit="m", minimum=MIN_STEP_M,
                          metavar="M")
    """Connect step in metres (the original work's 0.6 m); at least ``MIN_STEP_M``, and at
    most the map's diagonal (checked by ``problem.solve``, which knows the map)."""
    time_budget: float | None = setting(
        1.0, "--time-budget", "planning wall time", unit="s", minimum=0.0, exclusive_minimum=True,
        maximum=MAX_TIME_BUDGET_S, metavar="S", unset_by="iterations", ui_default=1.0)
    """Wall-clock budget in seconds (None: iterations only), the cap: the informed planner
    stops before it once its path cannot shorten by more than a percent (``rrt_star.Done``).
    After shortening, 1 s of informed RRT* is within a percent of 2 s on the course maps, and
    a whole mission stays near 3 s."""
    max_iterations: int | None = setting(
        None, "--iterations", "iteration budget; with it, the same seed gives the same plan on"
        " any machine", minimum=1, maximum=MAX_ITERATIONS, integer=True, metavar="N", ui=False,
        default_text="none")
    """Iteration budget (None: time only). Same seed and iterations: identical result."""
    seed: int = setting(0, "--seed", "random seed (the gusts' too)", minimum=0, maximum=MAX_SEED,
                        integer=True, metavar="N")
    goal_bias: float = 0.05
    """Fraction of samples placed at the goal until a solution exists."""
    bridge_fraction: float = 0.1
    """Fraction of samples from the bridge test, which finds narrow gaps."""
    rewire_factor: float = 1.1
    """Multiplies the RRT* radius constant gamma* (Karaman & Frazzoli 2011), as OMPL does."""
    radius_max: float | None = None
    """Cap eta on the RRT* radius; default the larger of 2.5 steps and 1/20 of the free box's
    diagonal (on a 160 m city a 1.5 m cap rewires too locally to converge in seconds)."""
    shortcut_iterations: int = 300
    """Random-pair shortcut attempts after the greedy line-of-sight pass."""

    def __post_init__(self) -> None:
        check_all(self)
        if self.time_budget is None and self.max_iterations is None:
            raise OptionsError("give a time budget, an iteration budget, or both")

    connect_reach_fraction: float = 0.2
    """RRT-Connect's step, as a fraction of the free box's diagonal (never below ``step``):
    OMPL's default range. Long steps keep its trees sparse; RRT* keeps the 0.6 m step."""

    def connect_reach(self, world: World) -> float:
        diagonal = float(np.linalg.norm(world.bound_hi - world.bound_lo))
        return max(self.step, self.connect_reach_fraction * diagonal)

    def eta(self, world: World) -> float:
        if self.radius_max is not None:
            return self.radius_max
        diagonal = float(np.linalg.norm(world.bound_hi - world.bound_lo))
        return max(2.5 * self.step, diagonal / 20.0)
