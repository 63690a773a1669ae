"""Nearest-neighbour and radius queries over a growing point set.

A scipy ``cKDTree`` over the older points, rebuilt when the points added since its last build
exceed a fixed fraction of it (so rebuilds cost O(log n) amortised per insertion), plus a short
linear buffer of the newest points, scanned with one vectorised distance computation.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


class NearestNeighbors:
    """Points in R^3, appended one at a time, with nearest and within-radius queries."""

    REBUILD_FRACTION = 0.25
    MIN_BUFFER = 64

    def __init__(self, capacity: int = 1024):
        self._points = np.empty((capacity, 3))
        self.n = 0
        self._tree: cKDTree | None = None
        self._tree_n = 0

    @property
    def points(self) -> np.ndarray:
        """The stored points, oldest first (a view: do not keep it across ``add``)."""
        return self._points[: self.n]

    def add(self, point) -> int:
        """Append a point; returns its index."""
        if self.n == len(self._points):
            grown = np.empty((2 * len(self._points), 3))
            grown[: self.n] = self._points[: self.n]
            self._points = grown
        self._points[self.n] = point
        self.n += 1
        if self.n - self._tree_n > max(self.MIN_BUFFER, self.REBUILD_FRACTION * self._tree_n):
            self._tree = cKDTree(self._points[: self.n])
            self._tree_n = self.n
        return self.n - 1

    def nearest(self, query) -> int:
        """Index of the stored point nearest to ``query`` (ties: the older point)."""
        best, best_d2 = -1, np.inf
        if self._tree is not None:
            d, best = self._tree.query(query)
            best_d2 = d * d
        if self.n > self._tree_n:
            buffer = self._points[self._tree_n : self.n] - query
            d2 = np.einsum("ij,ij->i", buffer, buffer)
            k = int(np.argmin(d2))
            if d2[k] < best_d2:
                best = self._tree_n + k
        return int(best)

    def within(self, query, radius: float) -> np.ndarray:
        """Indices of the stored points within ``radius`` of ``query`` (closed ball)."""
        found = []
        if self._tree is not None:
            found = self._tree.query_ball_point(query, radius)
        if self.n > self._tree_n:
            buffer = self._points[self._tree_n : self.n] - query
            d2 = np.einsum("ij,ij->i", buffer, buffer)
            extra = np.flatnonzero(d2 <= radius * radius) + self._tree_n
            return np.concatenate([np.asarray(found, dtype=np.int64), extra])
        return np.asarray(found, dtype=np.int64)
