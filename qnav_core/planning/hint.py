"""An earlier plan's path as a start for a new search between moved ends (a full re-plan after
the user moved the start or goal): the informed planner refines it instead of a first solution
that is usually longer, and stops as soon as it no longer improves
(``HINT_STALL_ITERATIONS`` in ``rrt_star``; on the city a moved start planned in 0.2-0.5 s
instead of the 1 s budget, 0.3-0.7 % shorter). Path reuse as in anytime re-planners
(Ferguson & Stentz's anytime RRTs; OMPL's experience-based planners)."""

from __future__ import annotations

import numpy as np

from ..world.space import World


def spliced_hint(world: World, start: np.ndarray, goal: np.ndarray, path: np.ndarray | None
                 ) -> np.ndarray | None:
    """``path`` as a free path from ``start`` to ``goal`` in ``world``: from ``start`` to the
    furthest of its points that ``start`` sees, along it to the nearest point after that which
    ``goal`` sees, then to ``goal``; None where no such splice is free (a block now cuts the
    path between them, or neither end sees any of it)."""
    if path is None or len(path) < 2:
        return None
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    points = np.asarray(path, dtype=float)
    seen = [k for k in range(len(points)) if world.segment_free(start, points[k])]
    if not seen:
        return None
    first = seen[-1]
    last = next((k for k in range(first, len(points)) if world.segment_free(points[k], goal)),
                None)
    if last is None:
        return None
    spliced = np.vstack([start, points[first:last + 1], goal])
    keep = np.r_[True, np.any(np.diff(spliced, axis=0) != 0.0, axis=1)]  # no repeated points
    spliced = spliced[keep]
    if len(spliced) < 2 or not world.path_free(spliced):
        return None
    return spliced
