"""Independent reference path lengths, for checking qnav's planner in tests and benchmarks.

These are deliberately simple, independent references used to check the fast code (the planner's
costs in ``tests/core/test_planning.py``, the "final/ref" column of ``benchmarks/planners.py``);
nothing in qnav's pipeline uses them. Slow and plain on purpose: clarity over speed.

A 26-connected grid over the inflated world, searched with Dijkstra (scipy.sparse.csgraph), then
pulled taut by line-of-sight shortcutting over a densely resampled path (a Theta*-like any-angle
finish). Written apart from qnav's planner on purpose: it shares only the world's exact segment
test, which has its own brute-force tests (``tests/core/test_world.py``).
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike

from qnav_core.world.space import World


def grid_path(
    world: World, start: ArrayLike, goal: ArrayLike, max_cells: int = 300_000
) -> np.ndarray | None:
    """Shortest 26-connected grid path from start to goal (both joined to their nearest free,
    visible grid node), or None if the grid finds none."""
    lo, hi = world.bound_lo, world.bound_hi
    h = float((np.prod(hi - lo) / max_cells) ** (1 / 3))
    shape = np.maximum(np.floor((hi - lo) / h).astype(int), 1)
    axes = [lo[i] + h * (np.arange(shape[i]) + 0.5) * ((hi[i] - lo[i]) / (h * shape[i]))
            for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    free = world.points_free(grid)
    index = np.full(len(grid), -1)
    index[free] = np.arange(free.sum())
    nodes = grid[free]
    ijk = np.stack(np.unravel_index(np.flatnonzero(free), shape), axis=1)
    rows, cols, weights = [], [], []
    for d in itertools.product((-1, 0, 1), repeat=3):
        if d <= (0, 0, 0):
            continue  # each undirected edge once
        other = ijk + d
        ok = np.all((other >= 0) & (other < shape), axis=1)
        a = np.flatnonzero(ok)
        b = index[np.ravel_multi_index(other[ok].T, shape)]
        keep = b >= 0
        a, b = a[keep], b[keep]
        seg_ok = world.segments_free(nodes[a], nodes[b])
        a, b = a[seg_ok], b[seg_ok]
        rows.append(a)
        cols.append(b)
        weights.append(np.linalg.norm(nodes[a] - nodes[b], axis=1))
    n = len(nodes)
    ends = []
    for point in (start, goal):
        p = np.asarray(point, dtype=float)
        order = np.argsort(np.linalg.norm(nodes - p, axis=1))[:200]
        visible = order[world.segments_free(np.broadcast_to(p, (len(order), 3)), nodes[order])]
        if visible.size == 0:
            return None
        ends.append(int(visible[0]))
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    graph = coo_matrix((w, (r, c)), shape=(n, n)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=ends[0], return_predecessors=True)
    if not np.isfinite(dist[ends[1]]):
        return None
    chain = [ends[1]]
    while chain[-1] != ends[0]:
        chain.append(int(pred[chain[-1]]))
    return np.vstack([np.asarray(start, float), nodes[chain[::-1]], np.asarray(goal, float)])


def pull_taut(world: World, path: np.ndarray, spacing: float = 0.05, rounds: int = 4) -> np.ndarray:
    """Resample every ``spacing`` metres and keep only the farthest visible point from each kept
    one; repeat. Each round can only shorten the path."""
    for _ in range(rounds):
        dense = [path[0]]
        for a, b in zip(path[:-1], path[1:]):
            k = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
            dense.extend(a + (b - a) * (np.arange(1, k + 1)[:, None] / k))
        dense = np.asarray(dense)
        kept, i = [0], 0
        while i < len(dense) - 1:
            later = dense[i + 1 :]
            ok = np.flatnonzero(world.segments_free(np.broadcast_to(dense[i], later.shape), later))
            i = i + 1 + (int(ok[-1]) if ok.size else 0)
            kept.append(i)
        path = dense[kept]
    return path


def length(path: np.ndarray) -> float:
    """Total length of a polyline (N, 3)."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def reference_length(
    world: World, start: ArrayLike, goal: ArrayLike, max_cells: int = 300_000
) -> float | None:
    """Length of the taut grid path, or None when the grid finds no path."""
    path = grid_path(world, start, goal, max_cells)
    return None if path is None else length(pull_taut(world, path))
