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

import numpy as np

from ..world import World
from .rrt_connect import rrt_connect
from .sampling import FreeSampler, InformedSampler
from .search import (
    Budget,
    PlannerOptions,
    Progress,
    SearchRecord,
    connect,
    rrt_star_gamma,
)
from .shortcut import resample
from .tree import Tree

_EPS = 1e-9


def rrt_star(
    world: World,
    start,
    goal,
    options: PlannerOptions,
    rng: np.random.Generator,
    progress: Progress | None = None,
) -> SearchRecord:
    """Search from ``start`` to ``goal`` (both free); see the module docstring."""
    budget = Budget(options, progress)
    gamma = rrt_star_gamma(world, rng, options.rewire_factor)
    eta, step = options.eta(world), options.step
    goal = [float(v) for v in goal]
    tree = Tree(start)
    seed_path = None
    if options.planner == "informed":
        # First solution by RRT-Connect (fastest), then refine it as RRT*: the path's points
        # enter the tree as a chain, each choosing its parent and rewiring like any new node.
        seed = rrt_connect(world, start, goal, options, rng, budget=budget)
        seed_path = seed.path
    sampler = FreeSampler(world, rng, options.bridge_fraction)
    informed = InformedSampler(world, rng, start, goal) if options.planner == "informed" else None
    goal_node = -1
    history: list[tuple[float, int, float]] = []
    time_to_first = None
    best = math.inf
    iteration = seed.iterations if options.planner == "informed" else 0
    if seed_path is not None:
        previous = 0
        for point in resample(seed_path, step)[1:].tolist():
            previous = _insert(world, tree, point, previous, gamma, eta)
        goal_node = previous
        best = float(tree.cost[goal_node])
        time_to_first = seed.time_to_first_s
        history.append((budget.elapsed(), iteration, best))

    def status() -> str:
        cost = f"best {best:.2f} m" if goal_node >= 0 else "no path yet"
        return f"{options.planner}: {tree.n:,} nodes, {cost}"

    while not budget.exhausted(iteration, status):
        iteration += 1
        if goal_node < 0 and rng.random() < options.goal_bias:
            target = goal
        else:
            target = informed.sample(best) if informed is not None and goal_node >= 0 else None
            if target is None:
                target = sampler.sample()
        nearest = tree.nn.nearest(target)
        previous = nearest
        for point in connect(world, tree.pos[nearest], target, step):
            node = _insert(world, tree, point, previous, gamma, eta)
            previous = node
            if goal_node < 0:
                if point == goal:
                    goal_node = node
                elif _distance(point, goal) <= step and world.segment_free(point, goal):
                    goal_node = tree.add(goal, node, tree.cost[node] + _distance(point, goal))
        if goal_node >= 0 and tree.cost[goal_node] < best - _EPS:
            best = float(tree.cost[goal_node])
            history.append((budget.elapsed(), iteration, best))
            if time_to_first is None:
                time_to_first = budget.elapsed()
    return SearchRecord(
        path=tree.path_to(goal_node) if goal_node >= 0 else None,
        tree_nodes=tree.pos.copy(),
        tree_parents=tree.parent.copy(),
        iterations=iteration,
        time_s=budget.elapsed(),
        time_to_first_s=time_to_first,
        cost_history=history,
    )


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
