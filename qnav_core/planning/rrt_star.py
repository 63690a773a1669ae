"""RRT* with the connect strategy (the original work's variant), anytime, optionally informed.

Each iteration samples a free point, finds the nearest node, and *connects*: lays nodes every
``step`` toward the sample until the next step would collide or the sample is reached. Each new
node takes the cheapest visible parent within the RRT* radius r(n) = min(gamma (log n / n)^(1/3),
eta), then rewires its neighbours through itself where that is cheaper (Karaman & Frazzoli 2011).
After the first solution it keeps refining until the budget ends; with ``informed`` it then samples
only the prolate spheroid that can still improve the path (Gammell et al. 2014), and it finds
its first solution with RRT-Connect, whose path then enters the RRT* tree node by node.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..world.space import World
from .common import (
    Budget,
    DeferredGamma,
    Progress,
    SearchRecord,
    connect,
    path_length,
)
from .rrt_connect import rrt_connect
from .sampling import FreeSampler, InformedSampler
from .shortcut import resample
from .tree import Tree

if TYPE_CHECKING:
    from .options import PlannerOptions

_EPS = 1e-9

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
) -> SearchRecord:
    """Search from ``start`` to ``goal`` (both free); see the module docstring. ``informed``:
    seed with RRT-Connect's first solution, then sample the informed spheroid."""
    label = "informed" if informed else "rrtstar"
    budget = Budget(options, progress)
    gamma = DeferredGamma(world, rng, options.rewire_factor)  # not needed for a first solution
    eta, step = options.eta(world), options.step
    goal = [float(v) for v in goal]
    tree = Tree(start)
    # First solution by RRT-Connect (fastest), then refine it as RRT*: the path's points
    # enter the tree as a chain, each choosing its parent and rewiring like any new node.
    seed = rrt_connect(world, start, goal, options, rng, budget=budget) if informed else None
    sampler = FreeSampler(world, rng, options.bridge_fraction)
    spheroid = InformedSampler(world, rng, start, goal) if informed else None
    goal_node: int | None = None
    history: list[tuple[float, int, float]] = []
    time_to_first = None
    best = math.inf
    iteration = seed.iterations if seed is not None else 0
    if seed is not None and seed.path is not None:
        goal_node = _insert_chain(world, tree, seed.path, step, gamma(), eta)
        best = float(tree.cost[goal_node])
        time_to_first = seed.time_to_first_s
        history.append((budget.elapsed(), iteration, best))

    def status() -> str:
        cost = f"best {best:.2f} m" if goal_node is not None else "no path yet"
        return f"{label}: {tree.n:,} nodes, {cost}"

    while not budget.exhausted(iteration, status):
        iteration += 1
        target = _target(rng, options, goal, goal_node is not None, sampler, spheroid, best)
        goal_node = _grow(world, tree, target, goal, goal_node, step, gamma(), eta, budget)
        if goal_node is not None and tree.cost[goal_node] < best - _EPS:
            best = float(tree.cost[goal_node])
            history.append((budget.elapsed(), iteration, best))
            if time_to_first is None:
                time_to_first = budget.elapsed()
    return SearchRecord(
        path=tree.path_to(goal_node) if goal_node is not None else None,
        tree_nodes=tree.pos.copy(),
        tree_parents=tree.parent.copy(),
        iterations=iteration,
        time_s=budget.elapsed(),
        time_to_first_s=time_to_first,
        cost_history=history,
    )


def _insert_chain(world: World, tree: Tree, path, step: float, gamma: float, eta: float) -> int:
    """Enter a first solution (from the root) into the tree, resampled every ``step`` (at most
    ``MAX_CHAIN_POINTS``), each point RRT*-inserted after the previous; returns the node of its
    last point (the goal)."""
    previous = 0
    spacing = max(step, path_length(path) / MAX_CHAIN_POINTS)
    for point in resample(path, spacing)[1:].tolist():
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
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


def _insert(world: World, tree: Tree, point, via: int, gamma: float, eta: float) -> int:
    """Add ``point`` (reachable from node ``via``) under its cheapest visible neighbour, then
    rewire the neighbours through it; returns the new node."""
    n = tree.n
    radius = min(gamma * (math.log(n + 1) / (n + 1)) ** (1 / 3), eta)
    near = tree.nn.within(point, radius)
    p = np.asarray(point)
    pos, cost = tree.pos, tree.cost
    dist = np.sqrt(((pos[near] - p) ** 2).sum(axis=1)) if near.size else np.zeros(0)
    through = cost[near] + dist
    via_cost = cost[via] + _distance(tree.pos[via], point)
    parent, parent_cost = via, via_cost
    # Cheapest first; the first visible candidate cheaper than ``via`` wins (``via`` is known free).
    for k in np.argsort(through):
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
