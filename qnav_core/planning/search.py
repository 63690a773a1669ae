"""What every tree search shares: options, budgets, the connect step, and the search's record."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..world import World

Progress = Callable[[float, str], None]
"""progress(fraction done 0-1, status text); called a few times a second at most."""


@dataclass(frozen=True)
class PlannerOptions:
    """Knobs of the tree searches, with the original work's values where it had them."""

    planner: str = "informed"
    """``rrtstar``, ``informed`` (RRT* with informed sampling after the first solution; the
    default, as it converges fastest on every bundled map) or ``rrtconnect``."""
    step: float = 0.6
    """Connect step in metres (the original work's 0.6 m)."""
    time_budget: float | None = 2.0
    """Wall-clock budget in seconds (None: iterations only)."""
    max_iterations: int | None = None
    """Iteration budget (None: time only). Same seed and iterations: identical result."""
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
    seed: int = 0

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(f"unknown planner {self.planner!r} (expected {', '.join(PLANNERS)})")
        if not self.step > 0:
            raise ValueError(f"step must be > 0, got {self.step}")
        if self.time_budget is None and self.max_iterations is None:
            raise ValueError("give a time budget, an iteration budget, or both")
        if self.time_budget is not None and not self.time_budget > 0:
            raise ValueError(f"time budget must be > 0 s, got {self.time_budget}")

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


PLANNERS = ("rrtstar", "informed", "rrtconnect")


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
    one is ``target`` itself when it is reached), stopping before the first step that collides."""
    a = [float(v) for v in origin]
    b = [float(v) for v in target]
    d = [b[i] - a[i] for i in range(3)]
    length = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if length == 0.0:
        return []
    n_full = int(length // step)
    points = [[a[i] + d[i] * (k * step / length) for i in range(3)] for k in range(1, n_full + 1)]
    if not points or length - n_full * step > 1e-9:
        points.append(b)
    elif points[-1] != b:
        points[-1] = b
    if world.segment_free(a, b):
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
    """Monte Carlo estimate of the free volume (for the RRT* radius)."""
    p = rng.uniform(world.bound_lo, world.bound_hi, size=(samples, 3))
    box = float(np.prod(world.bound_hi - world.bound_lo))
    return box * max(float(world.points_free(p).mean()), 1.0 / samples)


def rrt_star_gamma(world: World, rng: np.random.Generator, rewire_factor: float) -> float:
    """gamma* = 2 (1 + 1/d)^(1/d) (mu(X_free) / zeta_d)^(1/d), d = 3 (Karaman & Frazzoli 2011)."""
    zeta = 4.0 / 3.0 * math.pi
    return rewire_factor * 2.0 * (4.0 / 3.0) ** (1 / 3) * (free_volume(world, rng) / zeta) ** (1 / 3)


def path_length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0
