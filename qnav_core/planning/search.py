"""What every tree search shares: options, budgets, the connect step, and the search's record."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..base.errors import OptionsError
from ..base.settings import check_all, setting
from ..world.space import World

Progress = Callable[[float, str], None]
"""progress(fraction done 0-1, status text); called a few times a second at most."""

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

MAX_CONNECT_POINTS = 1000
"""Most points one ``connect`` call lays: with a tiny step a single call toward a far sample
would otherwise lay (and the tree insert) millions between two budget checks. The default
0.6 m step needs at most 390 on the 163 m city (234 m across), so this bound never changes its plans."""


def _planner_names() -> tuple[str, ...]:
    from .registry import PLANNERS  # the registry imports the searches, which import this module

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
    most the map's diagonal (checked by ``problem.plan``, which knows the map)."""
    time_budget: float | None = setting(
        1.0, "--time-budget", "planning wall time", unit="s", minimum=0.0, exclusive_minimum=True,
        maximum=MAX_TIME_BUDGET_S, metavar="S", unset_by="iterations", ui_default=1.0)
    """Wall-clock budget in seconds (None: iterations only). After shortening, 1 s of informed
    RRT* is within a percent of 2 s on the course maps, and a whole mission stays near 3 s."""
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


@dataclass
class SearchRecord:
    """A search's outcome: the path (None if none), the tree for drawing, and its statistics."""

    path: np.ndarray | None
    tree_nodes: np.ndarray
    tree_parents: np.ndarray
    iterations: int
    time_s: float
    time_to_first_s: float | None
    cost_history: list[tuple[float, int, float]] = field(default_factory=list)
    """(seconds since start, iteration, best cost) each time the best cost dropped."""


class Budget:
    """Iteration and wall-time limits, checked cheaply every iteration."""

    def __init__(self, options: PlannerOptions, progress: Progress | None = None):
        self.start = time.perf_counter()
        self.deadline = self.start + options.time_budget if options.time_budget else math.inf
        self.max_iterations = options.max_iterations or math.inf
        self.progress = progress
        self._next_report = self.start

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def out_of_time(self) -> bool:
        """Past the wall-time budget (never, with iterations only): for loops inside one
        iteration, so that an iteration that lays many nodes still ends near the deadline."""
        return time.perf_counter() >= self.deadline

    def exhausted(self, iteration: int, status: Callable[[], str]) -> bool:
        now = time.perf_counter()
        if self.progress is not None and now >= self._next_report:
            self._next_report = now + 0.1
            by_time = (now - self.start) / (self.deadline - self.start) if self.deadline < math.inf else 0
            by_iter = iteration / self.max_iterations if self.max_iterations < math.inf else 0
            self.progress(min(1.0, max(by_time, by_iter)), status())
        return iteration >= self.max_iterations or now >= self.deadline


def connect(world: World, origin, target, step: float) -> list[list[float]]:
    """The connect strategy: points every ``step`` from ``origin`` toward ``target`` (the last
    one is ``target`` itself when it is reached), stopping before the first step that collides,
    and after ``MAX_CONNECT_POINTS`` (short of a target farther than that many steps)."""
    a = [float(v) for v in origin]
    b = [float(v) for v in target]
    d = [b[i] - a[i] for i in range(3)]
    length = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if length == 0.0 or not math.isfinite(length) or not step > 0.0:
        return []
    n_full = int(length // step)
    capped = n_full > MAX_CONNECT_POINTS
    if capped:
        n_full = MAX_CONNECT_POINTS
    points = [[a[i] + d[i] * (k * step / length) for i in range(3)] for k in range(1, n_full + 1)]
    if not capped:  # the last point is the target itself
        if not points or length - n_full * step > 1e-9:
            points.append(b)
        elif points[-1] != b:
            points[-1] = b
    if world.segment_free(a, points[-1]):
        return points
    out = []
    previous = a
    for p in points:
        if not world.segment_free(previous, p):
            break
        out.append(p)
        previous = p
    return out


def free_volume(world: World, rng: np.random.Generator, samples: int = 20_000) -> float:
    """Monte Carlo estimate of the free volume (for the RRT* radius). A box too large for
    floats (map files cannot give one: their coordinates are within 1e6 m) is sampled without
    forming its extents, and its volume is capped at the largest float."""
    lo, hi = world.bound_lo, world.bound_hi
    with np.errstate(over="ignore"):
        extents = hi - lo
        box = float(np.prod(extents))
    if math.isfinite(box):
        p = rng.uniform(lo, hi, size=(samples, 3))
        return box * max(float(world.points_free(p).mean()), 1.0 / samples)
    u = rng.random((samples, 3))
    p = lo * (1.0 - u) + hi * u  # no overflow: neither term exceeds the larger bound
    fraction = max(float(world.points_free(p).mean()), 1.0 / samples)
    half = hi / 2.0 - lo / 2.0  # finite for any finite bounds
    log_volume = float(np.log(half).sum()) + 3.0 * math.log(2.0) + math.log(fraction)
    return math.exp(min(log_volume, math.log(sys.float_info.max)))


def rrt_star_gamma(world: World, rng: np.random.Generator, rewire_factor: float) -> float:
    """gamma* = 2 (1 + 1/d)^(1/d) (mu(X_free) / zeta_d)^(1/d), d = 3 (Karaman & Frazzoli 2011)."""
    zeta = 4.0 / 3.0 * math.pi
    return rewire_factor * 2.0 * (4.0 / 3.0) ** (1 / 3) * (free_volume(world, rng) / zeta) ** (1 / 3)


def path_length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0
