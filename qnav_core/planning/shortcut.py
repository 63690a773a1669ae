"""Path shortening: the original work's greedy line-of-sight pass, and random-pair shortcuts.

Both only ever replace a stretch of path by a straight segment the world calls free, so the
result never collides and is never longer (triangle inequality).
"""

from __future__ import annotations

import numpy as np

from ..world import World


def shortcut_greedy(world: World, path: np.ndarray) -> np.ndarray:
    """From each kept waypoint, jump to the farthest later waypoint still in line of sight."""
    path = np.asarray(path, dtype=float)
    if len(path) <= 2:
        return path.copy()
    kept = [0]
    i = 0
    while i < len(path) - 1:
        later = path[i + 1 :]
        visible = world.segments_free(np.broadcast_to(path[i], later.shape), later)
        hits = np.flatnonzero(visible)
        # The next waypoint is always reachable along the path itself.
        i = i + 1 + (int(hits[-1]) if hits.size else 0)
        kept.append(i)
    return path[kept]


def shortcut_random(
    world: World, path: np.ndarray, rng: np.random.Generator, attempts: int
) -> np.ndarray:
    """Try ``attempts`` shortcuts between random points on two random segments of the path
    (OMPL's ``PathSimplifier::shortcutPath`` idea), keeping those that are free and shorter."""
    path = np.asarray(path, dtype=float).copy()
    for _ in range(attempts):
        n_seg = len(path) - 1
        if n_seg < 2:
            break
        a, b = sorted(rng.choice(n_seg, size=2, replace=False))
        ta, tb = rng.random(2)
        pa = path[a] + ta * (path[a + 1] - path[a])
        pb = path[b] + tb * (path[b + 1] - path[b])
        along = (
            np.linalg.norm(path[a + 1] - pa)
            + np.linalg.norm(np.diff(path[a + 1 : b + 1], axis=0), axis=1).sum()
            + np.linalg.norm(pb - path[b])
        )
        if np.linalg.norm(pb - pa) < along - 1e-9 and world.segment_free(pa, pb):
            path = np.vstack([path[: a + 1], pa, pb, path[b + 1 :]])
    return _drop_duplicates(path)


def _drop_duplicates(path: np.ndarray) -> np.ndarray:
    keep = np.r_[True, np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-12]
    return path[keep]


def shorten(world: World, path: np.ndarray, rng: np.random.Generator, attempts: int) -> np.ndarray:
    """Greedy pass, random shortcuts, then a last greedy pass to drop what became redundant."""
    path = shortcut_greedy(world, path)
    if attempts > 0:
        path = shortcut_greedy(world, shortcut_random(world, path, rng, attempts))
    return path
