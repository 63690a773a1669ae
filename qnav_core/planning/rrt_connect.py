"""RRT-Connect (Kuffner & LaValle 2000): two trees, from the start and from the goal, each
extended by the connect strategy toward a sample and then toward the other tree's newest node.
Fastest to a first solution; not asymptotically optimal (shortcutting does the smoothing)."""

from __future__ import annotations

import numpy as np

from ..world import World
from .sampling import FreeSampler
from .search import Budget, PlannerOptions, Progress, SearchRecord, connect, path_length
from .tree import Tree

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
    """Grow both trees until they meet or ``budget`` (default: from ``options``) ends."""
    budget = budget or Budget(options, progress)
    trees = [Tree(start), Tree(goal)]  # trees[0] grows from the start
    sampler = FreeSampler(world, rng, options.bridge_fraction)
    grow, other = 0, 1
    iteration = 0
    path = None
    # Time to a solution through a narrow gap is heavy-tailed: trees that grew into dead ends
    # stay there. Restart from scratch after RESTART_AFTER iterations, doubling each time.
    span = RESTART_AFTER
    restart_at = span

    def status() -> str:
        return f"rrtconnect: {trees[0].n + trees[1].n:,} nodes, no path yet"

    while path is None and not budget.exhausted(iteration, status):
        iteration += 1
        target = sampler.sample()
        new = _extend(world, trees[grow], target, options.step)
        if new >= 0:
            reached = trees[grow].pos[new].tolist()
            meet = _extend(world, trees[other], reached, options.step)
            if meet >= 0 and trees[other].pos[meet].tolist() == reached:
                ends = {grow: new, other: meet}
                head = trees[0].path_to(ends[0])
                tail = trees[1].path_to(ends[1])[::-1]
                path = np.vstack([head, tail[1:]])
        grow, other = other, grow
        if path is None and iteration >= restart_at:
            trees = [Tree(start), Tree(goal)]
            span *= 2
            restart_at = iteration + span
    elapsed = budget.elapsed()
    offset = trees[0].n
    parents = np.concatenate(
        [trees[0].parent, np.where(trees[1].parent >= 0, trees[1].parent + offset, -1)]
    )
    return SearchRecord(
        path=path,
        tree_nodes=np.vstack([trees[0].pos, trees[1].pos]),
        tree_parents=parents,
        iterations=iteration,
        time_s=elapsed,
        time_to_first_s=elapsed if path is not None else None,
        cost_history=[(elapsed, iteration, path_length(path))] if path is not None else [],
    )


def _extend(world: World, tree: Tree, target, step: float) -> int:
    """Connect the tree's nearest node toward ``target``; the last node added, or -1."""
    node = tree.nn.nearest(target)
    last = -1
    for point in connect(world, tree.pos[node], target, step):
        node = tree.add(point, node, 0.0)
        last = node
    return last
