"""RRT* with the connect strategy (the original work's variant), anytime, optionally informed.

Each iteration samples a free point, finds the nearest node, and *connects*: lays nodes every
``step`` toward the sample until the next step would collide or the sample is reached. Each new
node takes the cheapest visible parent within the RRT* radius r(n) = min(gamma (log n / n)^(1/3),
eta), then rewires its neighbours through itself where that is cheaper (Karaman & Frazzoli 2011).
After the first solution it keeps refining until the budget ends; with ``informed`` it then samples
only the prolate spheroid that can still improve the path (Gammell et al. 2014), it finds
its first solution with RRT-Connect, whose path then enters the RRT* tree node by node, and it
stops before the budget once its path cannot shorten by more than ``CONVERGED_FRACTION``
(``Done``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..world.space import World
from .common import (
    Budget,
    DeferredGamma,
    Progress,
    SearchRecord,
    Stop,
    connect,
    path_length,
)
from .compiled import refine_compiled
from .rrt_connect import rrt_connect
from .sampling import FreeSampler, InformedSampler
from .shortcut import resample
from .tree import Tree, path_to

if TYPE_CHECKING:
    from .options import PlannerOptions

_EPS = 1e-9

CONVERGED_FRACTION = 0.01
"""eps of the informed planner's stop rules (``Done``): it stops once its best path can no
longer shorten by more than 1 % of its length. A percent is within the planner's own noise:
the shortened paths of different seeds differ by 0.1-4 % on the bundled maps (2 s budgets),
and shortening removes more than that from a raw tree path."""

STALL_ITERATIONS = 2000
"""K of the stall rule (``Done``): the fewest iterations without a drop of
``CONVERGED_FRACTION`` that count as a stall; a search whose last such drop came later than
that waits as long again as it had run (improvements come ever more rarely as the tree grows,
and a plateau of a thousand iterations is sometimes followed by a drop of 10-40 %: a new way
round an obstacle). Measured on 14 maps x 4 seeds with 10,000-iteration budgets: the 25
searches the rules stopped early (19 stalled, 6 converged, at 4,200 iterations on average)
ended with shortened paths within 0.32 % of the full budget's (median 0.000 %, worst: window,
seed 3); K = 1000 stopped forest's seed 0 at 1,058 iterations, 6 % longer."""

STALL_CAP_ITERATIONS = 4000
"""The longest wait of the stall rule (``Done``): min(max(``STALL_ITERATIONS``, a), this).
With the compiled refinement a second is 10,000-40,000 iterations, and "as long again as it
had run" let a search that improved at iteration 15,000 wait 15,000 more. Measured on 14 maps
x 4 seeds (the bundled maps, the course's, RotorPy's pillar; 40,000-iteration budgets,
compiled): against the same searches run to 40,000 iterations without the stall rule, the
shortened paths were +0.000 % (median; mean 0.12 %, worst 1.47 %) without the cap, +0.07 %
(mean 0.19 %, worst 1.45 %) with a cap of 4,000, +0.21 % (worst 1.77 %) with 2,000; the cap of
4,000 planned in 0.51 s (median; mean 0.74 s) against 0.73 s (mean 1.94 s) without it."""

HINT_STALL_ITERATIONS = 500
"""K of the stall rule for a search that starts from a hint (``hint``: an earlier plan's path,
refined already): its tree holds that path from the first iterations, and more waiting buys
nothing. Measured on the city and the forest, the start moved by +-0.3 and +-0.6 m: the same
shortened paths after K = 500 as after 2,000 (one of eight 0.01 m longer, with an iteration
budget and with a time budget), the city's search 561 iterations instead of 2,061."""

MAX_CHAIN_POINTS = 1000
"""Most points of the first solution entered into the tree (``_insert_chain``, which no budget
interrupts): every ``step`` along the path, or every 1/1000 of it where that is longer. The
default 0.6 m step needs a few hundred on the bundled maps (a 600 m path would need 1000)."""


def rrt_star(
    world: World,
    start,
    goal,
    options: PlannerOptions,
    rng: np.random.Generator,
    progress: Progress | None = None,
    *,
    informed: bool = False,
    hint: np.ndarray | None = None,
) -> SearchRecord:
    """Search from ``start`` to ``goal`` (both free); see the module docstring. ``informed``:
    seed with RRT-Connect's first solution (or ``hint``, a free path between the ends, where it
    is shorter or RRT-Connect found none), then sample the informed spheroid, and stop when
    done (``Done``) or at the budget; plain RRT* always runs to its budget (and takes no
    hint)."""
    budget = Budget(options, progress)
    gamma = DeferredGamma(world, rng, options.rewire_factor)  # not needed for a first solution
    goal = [float(v) for v in goal]
    done = Done(start, goal) if informed else None
    # First solution by RRT-Connect (fastest), then refine it as RRT*: the path's points
    # enter the tree as a chain, each choosing its parent and rewiring like any new node.
    seed = rrt_connect(world, start, goal, options, rng, budget=budget) if informed else None
    if seed is not None and hint is not None and (
            seed.path is None or path_length(hint) < path_length(seed.path)):
        seed = replace(seed, path=np.asarray(hint, dtype=float))
        done.stall_iterations = HINT_STALL_ITERATIONS
    if seed is not None and seed.path is not None:
        if done.stop(seed.iterations, path_length(seed.path)) == Stop.CONVERGED:
            return replace(seed, stop=Stop.CONVERGED)  # nothing left to refine
    search = _Refinement(world, Tree(start), goal, options, rng, gamma, informed)
    iteration = seed.iterations if seed is not None else 0
    seed_first = seed.time_to_first_s if seed is not None else None
    chain = _chain_points(seed.path, options.step) if seed is not None and seed.path is not None else None
    refined = refine_compiled(world, search.tree.pos[0], goal, options, rng, gamma(),
                              search.spheroid, done,
                              (CONVERGED_FRACTION, done.stall_iterations if done else
                               STALL_ITERATIONS, STALL_CAP_ITERATIONS),
                              chain, budget, iteration, search.label)
    if refined is not None:  # the compiled refinement (``compiled.py``): the same tree
        return _compiled_record(refined, budget, seed_first)
    if chain is not None:
        search.enter(chain, budget.elapsed(), iteration)
    stop = search.run(budget, iteration, done)
    return search.record(budget, stop, seed_first)


def _compiled_record(refined: tuple, budget: Budget, seed_first: float | None) -> SearchRecord:
    """The compiled refinement's outcome as the twin's ``_Refinement.record`` gives it."""
    stop, iterations, nodes, parents, goal_node, history = refined
    path = path_to(nodes, parents, goal_node) if goal_node is not None else None
    first = seed_first if seed_first is not None else (history[0][0] if history else None)
    return SearchRecord(path=path, tree_nodes=nodes, tree_parents=parents, iterations=iterations,
                        time_s=budget.elapsed(), time_to_first_s=first,
                        cost_history=history, stop=stop)


class _Refinement:
    """The RRT* tree of one search, its samplers and its best path so far."""

    def __init__(self, world: World, tree: Tree, goal: list[float], options: PlannerOptions,
                 rng: np.random.Generator, gamma: DeferredGamma, informed: bool):
        self.world, self.tree, self.goal, self.options, self.rng = world, tree, goal, options, rng
        self.gamma, self.eta, self.step = gamma, options.eta(world), options.step
        self.label = "informed" if informed else "rrtstar"
        self.sampler = FreeSampler(world, rng, options.bridge_fraction)
        self.spheroid = InformedSampler(world, rng, tree.pos[0], goal) if informed else None
        self.goal_node: int | None = None
        self.best = math.inf
        self.history: list[tuple[float, int, float]] = []
        self.time_to_first: float | None = None
        self.iteration = 0

    def status(self) -> str:
        cost = f"best {self.best:.2f} m" if self.goal_node is not None else "no path yet"
        return f"{self.label}: {self.tree.n:,} nodes, {cost}"

    def enter(self, chain: np.ndarray, elapsed: float, iteration: int) -> None:
        """Take a first solution (RRT-Connect's, as ``_chain_points``) into the tree as a chain
        of RRT* inserts."""
        self.goal_node = _insert_chain(self.world, self.tree, chain, self.gamma(), self.eta)
        self.best = float(self.tree.cost[self.goal_node])
        self.history.append((elapsed, iteration, self.best))

    def run(self, budget: Budget, iteration: int, done: Done | None) -> Stop:
        """Iterate until the budget ends or ``done`` says so; returns the rule that ended it."""
        tree, gamma = self.tree, self.gamma
        while not budget.exhausted(iteration, self.status):
            iteration += 1
            solved = self.goal_node is not None
            target = _target(self.rng, self.options, self.goal, solved, self.sampler,
                             self.spheroid, self.best)
            self.goal_node = _grow(self.world, tree, target, self.goal, self.goal_node,
                                   self.step, gamma(), self.eta, budget)
            if self.goal_node is not None and tree.cost[self.goal_node] < self.best - _EPS:
                self.best = float(tree.cost[self.goal_node])
                self.history.append((budget.elapsed(), iteration, self.best))
                if self.time_to_first is None:
                    self.time_to_first = budget.elapsed()
            if done is not None and self.goal_node is not None:
                stop = done.stop(iteration, self.best)
                if stop is not None:
                    self.iteration = iteration
                    return stop
        self.iteration = iteration
        return budget.stop(iteration)

    def record(self, budget: Budget, stop: Stop, seed_first: float | None) -> SearchRecord:
        goal_node = self.goal_node
        return SearchRecord(
            path=self.tree.path_to(goal_node) if goal_node is not None else None,
            tree_nodes=self.tree.pos.copy(),
            tree_parents=self.tree.parent.copy(),
            iterations=self.iteration,
            time_s=budget.elapsed(),
            time_to_first_s=seed_first if seed_first is not None else self.time_to_first,
            cost_history=self.history,
            stop=stop,
        )


class Done:
    """When an informed search stops before its budget: its best cost ``c`` can no longer drop
    by more than ``CONVERGED_FRACTION`` of itself, because it is within that fraction of the
    straight line between the ends (``converged``: no path is shorter than that line, the
    informed set's own bound), or because it has not dropped by that fraction since it last
    did, at iteration a, for min(max(``STALL_ITERATIONS``, a), ``STALL_CAP_ITERATIONS``)
    iterations (``stalled``). Counted in iterations, never seconds, so that an iteration budget
    gives the same plan on any machine (and a time budget stops at the same iteration on any
    machine fast enough to reach it)."""

    def __init__(self, start, goal, stall_iterations: int = STALL_ITERATIONS):
        self.c_min = math.dist([float(v) for v in start], [float(v) for v in goal])
        self.anchor_cost = math.inf
        self.anchor_iteration = 0
        self.stall_iterations = stall_iterations
        """K of the stall rule (``HINT_STALL_ITERATIONS`` for a search from a hint)."""

    def stop(self, iteration: int, best: float) -> Stop | None:
        """The rule that ends the search after ``iteration`` with best cost ``best``, if any."""
        if best <= (1.0 + CONVERGED_FRACTION) * self.c_min:
            return Stop.CONVERGED
        if best < (1.0 - CONVERGED_FRACTION) * self.anchor_cost:
            self.anchor_cost, self.anchor_iteration = best, iteration
        wait = min(max(self.stall_iterations, self.anchor_iteration), STALL_CAP_ITERATIONS)
        if iteration - self.anchor_iteration >= wait:
            return Stop.STALLED
        return None


def _chain_points(path: np.ndarray, step: float) -> np.ndarray:
    """A first solution's points as the tree takes them: resampled every ``step`` (at most
    ``MAX_CHAIN_POINTS``), without the root."""
    spacing = max(step, path_length(path) / MAX_CHAIN_POINTS)
    return resample(path, spacing)[1:]


def _insert_chain(world: World, tree: Tree, chain: np.ndarray, gamma: float, eta: float) -> int:
    """Enter a first solution's points (``_chain_points``) into the tree, each RRT*-inserted
    after the previous; returns the node of its last point (the goal)."""
    previous = 0
    for point in chain.tolist():
        previous = _insert(world, tree, point, previous, gamma, eta)
    return previous


def _target(rng: np.random.Generator, options: PlannerOptions, goal: list[float], solved: bool,
            sampler: FreeSampler, spheroid: InformedSampler | None, best: float) -> list[float]:
    """The point to grow toward: the goal (with the goal bias, until solved), else a sample
    of the informed spheroid once solved, else a free sample. Draws in that order, so that a
    seed gives the same tree."""
    if not solved and rng.random() < options.goal_bias:
        return goal
    target = spheroid.sample(best) if spheroid is not None and solved else None
    if target is None:
        target = sampler.sample()
    return target


def _grow(world: World, tree: Tree, target, goal: list[float], goal_node: int | None, step: float,
          gamma: float, eta: float, budget: Budget | None = None) -> int | None:
    """CONNECT from the nearest node toward ``target``, each new node RRT*-inserted (stopping
    early once ``budget`` is out of time: a tiny step lays many nodes in one iteration); returns
    the goal's node (``goal_node``, or the first new one to reach the goal, or None)."""
    previous = tree.nn.nearest(target)
    for point in connect(world, tree.pos[previous], target, step):
        node = _insert(world, tree, point, previous, gamma, eta)
        previous = node
        if goal_node is None:
            goal_node = _reach_goal(world, tree, point, node, goal, step)
        if budget is not None and budget.out_of_time():
            break
    return goal_node


def _reach_goal(world: World, tree: Tree, point, node: int, goal: list[float], step: float
                ) -> int | None:
    """The goal's node if new node ``node`` (at ``point``) is the goal or sees it within a step
    (then the goal is added under it), else None."""
    if point == goal:
        return node
    if _distance(point, goal) <= step and world.segment_free(point, goal):
        return tree.add(goal, node, tree.cost[node] + _distance(point, goal))
    return None


def _distance(a, b) -> float:
    # Products, not ** 2: libm's pow (Python's float **) can be an ulp off the product, and
    # the compiled refinement multiplies.
    d0, d1, d2 = float(a[0] - b[0]), float(a[1] - b[1]), float(a[2] - b[2])
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


def _insert(world: World, tree: Tree, point, via: int, gamma: float, eta: float) -> int:
    """Add ``point`` (reachable from node ``via``) under its cheapest visible neighbour, then
    rewire the neighbours through it; returns the new node."""
    n = tree.n
    radius = min(gamma * (math.log(n + 1) / (n + 1)) ** (1 / 3), eta)
    near = tree.nn.within(point, radius)
    pos, cost = tree.pos, tree.cost
    d = pos[near] - np.asarray(point)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    dist = np.sqrt(x * x + y * y + z * z)  # summed x, y, z, as the compiled refinement sums
    through = cost[near] + dist
    via_cost = cost[via] + _distance(tree.pos[via], point)
    parent, parent_cost = via, via_cost
    # Cheapest first (ties: the older neighbour); the first visible candidate cheaper than
    # ``via`` wins (``via`` is known free).
    for k in np.argsort(through, kind="stable"):
        if through[k] >= via_cost - _EPS:
            break
        candidate = int(near[k])
        if world.segment_free(pos[candidate], point):
            parent, parent_cost = candidate, float(through[k])
            break
    node = tree.add(point, parent, parent_cost)
    # Rewire: neighbours that get cheaper through the new node.
    cost = tree.cost
    gain = cost[near] - (parent_cost + dist)
    for k in np.flatnonzero(gain > _EPS):
        j = int(near[k])
        new_cost = parent_cost + float(dist[k])
        # Re-read the cost: an earlier rewire in this loop may have lowered it already.
        if j == parent or tree.cost[j] - new_cost <= _EPS:
            continue
        if world.segment_free(point, tree.pos[j]):
            tree.rewire(j, node, new_cost)
    return node
