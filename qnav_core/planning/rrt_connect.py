"""RRT-Connect (Kuffner & LaValle 2000): two trees, from the start and from the goal. Each
iteration EXTENDs one tree by a single step toward a sample and then CONNECTs the other tree
toward the new node (steps until blocked or reached), the trees swapping roles. Fastest to a
first solution; not asymptotically optimal (shortcutting does the smoothing). Gap samples
from the bridge test also yield *passages* (see ``FreeSampler.passages``) that a tree reaching
either end takes whole."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..world.space import World
from .common import (
    TRAPPED,
    Budget,
    Grown,
    GrowState,
    Progress,
    SearchRecord,
    Stop,
    connect,
    grown,
    path_length,
)
from .compiled import search_compiled
from .sampling import FreeSampler
from .tree import Tree

if TYPE_CHECKING:
    from .options import PlannerOptions

MAX_PASSAGES = 64
"""Passages kept waiting for a tree at once."""

RESTART_AFTER = 2000
"""Iterations before the first restart of an unsuccessful RRT-Connect (then 4000 more, ...)."""


def rrt_connect(
    world: World,
    start,
    goal,
    options: PlannerOptions,
    rng: np.random.Generator,
    progress: Progress | None = None,
    budget: Budget | None = None,
) -> SearchRecord:
    """Grow both trees until they meet or ``budget`` (default: from ``options``) ends; where the
    straight line between the ends is free, that is the path, found before any iteration (no
    generator draw either: elsewhere, a seed's trees are what they were without the check).

    Time to a solution through a narrow gap is heavy-tailed: trees that grew into dead ends stay
    there. So the trees restart from scratch after ``RESTART_AFTER`` iterations, doubling each
    time. Searches on the compiled kernel where it runs (``compiled.py``: the same trees for
    the same generator state), else here on the plain twin."""
    budget = budget or Budget(options, progress)
    record = search_compiled(world, start, goal, options, rng, budget, RESTART_AFTER, MAX_PASSAGES)
    if record is not None:
        return record
    search = _TwoTrees(world, start, goal, options, rng)
    iteration = 0
    path = search.straight()
    span = restart_at = RESTART_AFTER
    while path is None and not budget.exhausted(iteration, search.status):
        iteration += 1
        path = search.iterate()
        if path is None and iteration >= restart_at:
            search.restart()
            span *= 2
            restart_at = iteration + span
    elapsed = budget.elapsed()
    return SearchRecord(
        path=path,
        tree_nodes=np.vstack([t.pos for t in search.trees]),
        tree_parents=search.parents(),
        iterations=iteration,
        time_s=elapsed,
        time_to_first_s=elapsed if path is not None else None,
        cost_history=[(elapsed, iteration, path_length(path))] if path is not None else [],
        stop=Stop.SOLVED if path is not None else budget.stop(iteration),
    )


class _TwoTrees:
    """The two trees, the sampler and the passages of one RRT-Connect search.

    Passages: free straight runs through narrow gaps, found from bridge samples. A tree that
    reaches one end of a passage takes it whole (its nodes are grafted on), which is how the
    trees get through gaps that random extensions almost never thread."""

    def __init__(self, world: World, start, goal, options: PlannerOptions,
                 rng: np.random.Generator):
        self.world, self.start, self.goal, self.rng = world, start, goal, rng
        self.sampler = FreeSampler(world, rng, options.bridge_fraction)
        self.reach = options.connect_reach(world)
        self.grow = 0  # the tree extended next; trees[0] grows from the start
        self.restart()

    def restart(self) -> None:
        self.trees = [Tree(self.start), Tree(self.goal)]
        self.passages: list[list[list[float]]] = []

    def straight(self) -> np.ndarray | None:
        """The straight line between the two roots, when it is free: the shortest path."""
        start, goal = self.trees[0].pos[0].tolist(), self.trees[1].pos[0].tolist()
        return np.array([start, goal]) if self.world.segment_free(start, goal) else None

    def status(self) -> str:
        return f"rrtconnect: {self.trees[0].n + self.trees[1].n:,} nodes, no path yet"

    def iterate(self) -> np.ndarray | None:
        """EXTEND the growing tree toward a sample and CONNECT the other to it (or graft a
        passage); then the trees swap roles. The path, when they meet."""
        tree = self.trees[self.grow]
        target = self.sampler.sample()
        if self.sampler.last_gap is not None and len(self.passages) < MAX_PASSAGES:
            self.passages.extend(self.sampler.passages(target, self.sampler.last_gap))
        step = _extend_once(self.world, tree, target, self.reach)
        path = self.meet(self.grow, step.node) if step.state != GrowState.TRAPPED else None
        if path is None and self.passages:
            path = self._take_passage(tree)
        self.grow = 1 - self.grow
        return path

    def _take_passage(self, tree: Tree) -> np.ndarray | None:
        k = int(self.rng.integers(len(self.passages)))
        for chain in (self.passages[k], self.passages[k][::-1]):
            step = _extend(self.world, tree, chain[0], self.reach)
            if step.state == GrowState.REACHED:
                node = step.node
                for point in chain[1:]:
                    node = tree.add(point, node, 0.0)
                self.passages.pop(k)
                return self.meet(self.grow, node)
        return None

    def meet(self, a: int, node: int) -> np.ndarray | None:
        """CONNECT the other tree toward node ``node`` of tree ``a``; the path if they meet."""
        b = 1 - a
        joined = _extend(self.world, self.trees[b], self.trees[a].pos[node].tolist(), self.reach)
        if joined.state != GrowState.REACHED:
            return None
        ends = {a: node, b: joined.node}
        head = self.trees[0].path_to(ends[0])
        tail = self.trees[1].path_to(ends[1])[::-1]
        return np.vstack([head, tail[1:]])

    def parents(self) -> np.ndarray:
        """Both trees' parents as one forest (-1 for the two roots)."""
        offset = self.trees[0].n
        second = self.trees[1].parent
        return np.concatenate([self.trees[0].parent, np.where(second >= 0, second + offset, -1)])


def _extend_once(world: World, tree: Tree, target, reach: float) -> Grown:
    """EXTEND: one step of at most ``reach`` from the nearest node toward ``target``, added if
    free."""
    node = tree.nn.nearest(target)
    origin = tree.pos[node]
    o = origin.tolist()
    d = [target[0] - o[0], target[1] - o[1], target[2] - o[2]]
    distance = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])  # summed as the kernel sums
    if distance == 0.0:
        return TRAPPED
    if distance > reach:
        f = reach / distance
        point = [o[0] + d[0] * f, o[1] + d[1] * f, o[2] + d[2] * f]
    else:
        point = list(target)
    if not world.segment_free(o, point):
        return TRAPPED
    return grown(tree.add(point, node, 0.0), distance <= reach)


def _extend(world: World, tree: Tree, target, step: float) -> Grown:
    """CONNECT the tree's nearest node toward ``target``, step by step until blocked."""
    node = tree.nn.nearest(target)
    last = None
    for point in connect(world, tree.pos[node], target, step):
        node = tree.add(point, node, 0.0)
        last = node
    return grown(last, last is not None and tree.pos[last].tolist() == list(target))
