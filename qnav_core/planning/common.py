"""What every tree search shares: its budget, the connect step and its named outcome, the
RRT* radius, and the search's record. The planners' options are ``options.py``."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import TYPE_CHECKING

import numpy as np

from ..world.space import World

if TYPE_CHECKING:
    from .options import PlannerOptions

Progress = Callable[[float, str], None]
"""progress(fraction done 0-1, status text); called a few times a second at most."""

MAX_CONNECT_POINTS = 1000
"""Most points one ``connect`` call lays: with a tiny step a single call toward a far sample
would otherwise lay (and the tree insert) millions between two budget checks. The default
0.6 m step needs at most 390 on the 163 m city (234 m across), so this bound never changes its plans."""


FREE_VOLUME_SAMPLES = 20_000
"""Monte Carlo samples of ``free_volume`` (three uniform draws each from the search's
generator, which ``rrt_star`` may skip past and make later: ``DeferredGamma``)."""


class Stop(StrEnum):
    """Which rule ended a search (``SearchRecord.stop``, ``PlanResult.stop``, plan.json's and
    report.json's ``stop``)."""

    SOLVED = "solved"
    """A first-solution search found its path (RRT-Connect: it stops there)."""
    CONVERGED = "converged"
    """The best cost is within ``rrt_star.CONVERGED_FRACTION`` of the straight line between
    the ends, which no path beats: it cannot shorten by more than that fraction."""
    STALLED = "stalled"
    """The best cost dropped by less than ``rrt_star.CONVERGED_FRACTION`` over the last
    ``rrt_star.STALL_ITERATIONS`` iterations."""
    BUDGET = "budget"
    """The time budget ended it."""
    ITERATIONS = "iterations"
    """The iteration budget ended it."""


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
    stop: Stop = Stop.BUDGET
    """Which rule ended the search."""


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

    def stop(self, iteration: int) -> Stop:
        """Which budget ended a search that ``exhausted`` stopped at ``iteration``."""
        return Stop.ITERATIONS if iteration >= self.max_iterations else Stop.BUDGET


class GrowState(Enum):
    """How growing a tree toward a target ended (OMPL's ``GrowState`` in ``RRTConnect.cpp``)."""

    TRAPPED = "trapped"
    """Nothing was added: the first step is blocked (or the target is the nearest node)."""
    ADVANCED = "advanced"
    """Nodes were added, short of the target."""
    REACHED = "reached"
    """The last node added is the target itself."""


@dataclass(frozen=True)
class Grown:
    """A grow's outcome: its state and the last node it added (None when trapped)."""

    state: GrowState
    node: int | None = None


TRAPPED = Grown(GrowState.TRAPPED)


def grown(node: int | None, reached: bool) -> Grown:
    """The outcome of a grow whose last added node is ``node`` (None: none added)."""
    if node is None:
        return TRAPPED
    return Grown(GrowState.REACHED if reached else GrowState.ADVANCED, node)


def connect(world: World, origin, target, step: float) -> list[list[float]]:
    """The connect strategy: points every ``step`` from ``origin`` toward ``target`` (the last
    one is ``target`` itself when it is reached), stopping before the first step that collides,
    and after ``MAX_CONNECT_POINTS`` (short of a target farther than that many steps)."""
    a = origin.tolist() if isinstance(origin, np.ndarray) else [float(v) for v in origin]
    b = target.tolist() if isinstance(target, np.ndarray) else [float(v) for v in target]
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


def free_volume(world: World, rng: np.random.Generator, samples: int = FREE_VOLUME_SAMPLES
                ) -> float:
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


class DeferredGamma:
    """``rrt_star_gamma``, drawn now and computed when first asked: its free-volume estimate
    (20,000 point tests: 5-70 ms on the bundled maps) is only needed once RRT* inserts a node,
    so the informed planner's first solution does not wait for it, and a search that stops
    at its first solution never pays it. The generator skips past the estimate's draws at
    once (``advance``: the same state as drawing them), and the estimate later draws them
    from a copy of the state it skipped, so every seed gives the same gamma and the same tree.
    A generator other than numpy's default PCG64 (or one holding a buffered 32-bit draw, which
    skipping would drop) is used at once."""

    def __init__(self, world: World, rng: np.random.Generator, rewire_factor: float):
        self.world, self.rewire_factor = world, rewire_factor
        self.value: float | None = None
        bits = rng.bit_generator
        self._state = bits.state
        if type(bits) is not np.random.PCG64 or self._state["has_uint32"]:
            self.value = rrt_star_gamma(world, rng, rewire_factor)
            return
        bits.advance(3 * FREE_VOLUME_SAMPLES)  # each uniform double is one 64-bit step

    def __call__(self) -> float:
        if self.value is None:
            skipped = np.random.PCG64()
            skipped.state = self._state
            self.value = rrt_star_gamma(self.world, np.random.Generator(skipped), self.rewire_factor)
        return self.value


def path_length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0
