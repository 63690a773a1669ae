"""RRT-Connect (Kuffner & LaValle 2000): two trees, from the start and from the goal. Each
iteration EXTENDs one tree by a single step toward a sample and then CONNECTs the other tree
toward the new node (steps until blocked or reached), the trees swapping roles. Fastest to a
first solution; not asymptotically optimal (shortcutting does the smoothing). Gap samples
from the bridge test also yield *passages* (see ``FreeSampler.passages``) that a tree reaching
either end takes whole."""

from __future__ import annotations

import numpy as np

from ..world.space import World
from .sampling import FreeSampler
from .search import Budget, PlannerOptions, Progress, SearchRecord, connect, path_length
from .tree import Tree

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
    """Grow both trees until they meet or ``budget`` (default: from ``options``) ends."""
    budget = budget or Budget(options, progress)
    trees = [Tree(start), Tree(goal)]  # trees[0] grows from the start
    sampler = FreeSampler(world, rng, options.bridge_fraction)
    grow, other = 0, 1
    reach = options.connect_reach(world)
    iteration = 0
    path = None
    # Time to a solution through a narrow gap is heavy-tailed: trees that grew into dead ends
    # stay there. Restart from scratch after RESTART_AFTER iterations, doubling each time.
    span = RESTART_AFTER
    restart_at = span

    def status() -> str:
        return f"rrtconnect: {trees[0].n + trees[1].n:,} nodes, no path yet"

    # Passages: free straight runs through narrow gaps, found from bridge samples. A tree that
    # reaches one end of a passage takes it whole (its nodes are grafted on), which is how the
    # trees get through gaps that random extensions almost never thread.
    passages: list[list[list[float]]] = []

    def meet(a: int, node: int) -> np.ndarray | None:
        """CONNECT the other tree toward node ``node`` of tree ``a``; the path if they meet."""
        b = 1 - a
        reached = trees[a].pos[node].tolist()
        joined = _extend(world, trees[b], reached, reach)
        if joined < 0 or trees[b].pos[joined].tolist() != reached:
            return None
        ends = {a: node, b: joined}
        head = trees[0].path_to(ends[0])
        tail = trees[1].path_to(ends[1])[::-1]
        return np.vstack([head, tail[1:]])

    while path is None and not budget.exhausted(iteration, status):
        iteration += 1
        target = sampler.sample()
        if sampler.last_gap is not None and len(passages) < MAX_PASSAGES:
            passages.extend(sampler.passages(target, sampler.last_gap))
        new = _extend_once(world, trees[grow], target, reach)
        if new >= 0:
            path = meet(grow, new)
        if path is None and passages:
            k = int(rng.integers(len(passages)))
            for chain in (passages[k], passages[k][::-1]):
                node = _extend(world, trees[grow], chain[0], reach)
                if node >= 0 and trees[grow].pos[node].tolist() == chain[0]:
                    for point in chain[1:]:
                        node = trees[grow].add(point, node, 0.0)
                    passages.pop(k)
                    path = meet(grow, node)
                    break
        grow, other = other, grow
        if path is None and iteration >= restart_at:
            trees = [Tree(start), Tree(goal)]
            passages.clear()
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


def _extend_once(world: World, tree: Tree, target, reach: float) -> int:
    """EXTEND: one step of at most ``reach`` from the nearest node toward ``target``, added if
    free; the new node, or -1."""
    node = tree.nn.nearest(target)
    origin = tree.pos[node]
    delta = np.asarray(target, dtype=float) - origin
    distance = float(np.linalg.norm(delta))
    if distance == 0.0:
        return -1
    point = (origin + delta * (reach / distance)).tolist() if distance > reach else list(target)
    if not world.segment_free(origin, point):
        return -1
    return tree.add(point, node, 0.0)


def _extend(world: World, tree: Tree, target, step: float) -> int:
    """Connect the tree's nearest node toward ``target``; the last node added, or -1."""
    node = tree.nn.nearest(target)
    last = -1
    for point in connect(world, tree.pos[node], target, step):
        node = tree.add(point, node, 0.0)
        last = node
    return last
