"""Nearest-neighbour and radius queries over a growing point set.

A scipy ``cKDTree`` over the older points plus a short linear buffer of the newest ones, scanned
with one vectorised distance computation. The tree covers a new prefix when the buffer exceeds
``4 sqrt(n)`` points: a rebuild costs O(n) and a scan O(buffer), so a buffer of order sqrt(n)
balances the two (measured here: 44 us to scan 2,500 points, 14 us for a tree query).

That schedule is kept as it is, but a tree is only built when a query needs it: a query over
at most ``BRUTE_NEAREST`` points scans them all at once instead (one numpy pass costs less than
a tree query, and RRT-Connect's trees rarely grow past it), and the tree a query builds is the
one the schedule names, so every answer is what the eager structure gave (radius queries in
ascending order, whichever answers them).
"""

from __future__ import annotations

import numpy as np

BRUTE_NEAREST = 1024
"""Up to this many points, ``nearest`` scans them all (measured: a scan of 1,000 points is
about as fast as one tree query with its buffer scan; below, it is faster)."""


class NearestNeighbors:
    """Points in R^3, appended one at a time, with nearest and within-radius queries."""

    BUFFER_FACTOR = 4.0
    MIN_BUFFER = 64

    def __init__(self, capacity: int = 1024):
        self._points = np.empty((capacity, 3))
        self.n = 0
        self._tree = None  # a scipy cKDTree, imported on first use (qnav --version stays fast)
        self._tree_n = 0
        """How many of the oldest points the tree covers (its schedule: ``add``)."""
        self._built_n = 0
        """How many points ``_tree`` was built over (it lags ``_tree_n`` until a query needs it)."""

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
        if self.n - self._tree_n > max(self.MIN_BUFFER, self.BUFFER_FACTOR * self._tree_n**0.5):
            self._tree_n = self.n
        return self.n - 1

    def _kdtree(self):
        """The tree over the oldest ``_tree_n`` points, built now if the schedule moved on."""
        if self._built_n != self._tree_n:
            self._tree = kdtree_class()(self._points[: self._tree_n])
            self._built_n = self._tree_n
        return self._tree

    def nearest(self, query) -> int:
        """Index of the stored point nearest to ``query``: the first of the smallest squared
        distances summed x, y, z in that order (``_squares``), as the compiled RRT-Connect
        scans them, so that both grow the same trees; a tie goes to the older point."""
        if self.n <= BRUTE_NEAREST:
            return int(_squares(self._points[: self.n], query).argmin())
        best, best_d2 = -1, np.inf
        tree = self._kdtree()
        if tree is not None:
            d, best = tree.query(query)
            best_d2 = d * d
        if self.n > self._tree_n:
            d2 = _squares(self._points[self._tree_n : self.n], query)
            k = int(np.argmin(d2))
            if d2[k] < best_d2:
                best = self._tree_n + k
        # The tree measures in its own arithmetic: settle the answer as the scan would, among
        # the points within a hair of the best one (a point stored twice, or a rounding apart).
        q = np.asarray(query, dtype=float)
        reach = float(np.sqrt(_squares(self._points[best : best + 1], q)[0]))
        near = self.within(q, reach * (1.0 + 1e-9) + 1e-300)
        return int(near[_squares(self._points[near], q).argmin()]) if len(near) > 1 else int(best)

    def within(self, query, radius: float) -> np.ndarray:
        """Indices of the stored points within ``radius`` of ``query`` (closed ball), ascending.
        Up to ``BRUTE_NEAREST`` points one scan answers without a tree (so that a plan whose
        tree stays small never imports scipy.spatial: 0.4 s of a 0.3 s budget); beyond, the
        tree's answer (sorted) and then the buffer's, which are all newer."""
        r2 = radius * radius
        if self.n <= BRUTE_NEAREST:
            return np.flatnonzero(_squares(self._points[: self.n], query) <= r2)
        # The tree measures in its own arithmetic: ask it a hair wider, then keep what the scan
        # keeps (``_squares``), so that the answer is the scan's, as the compiled RRT* takes it.
        found = self._kdtree().query_ball_point(query, radius * (1.0 + 1e-9) + 1e-300,
                                                return_sorted=True)
        found = np.asarray(found, dtype=np.int64)
        found = found[_squares(self._points[found], query) <= r2]
        if self.n > self._tree_n:
            buffer = _squares(self._points[self._tree_n : self.n], query)
            return np.concatenate([found, np.flatnonzero(buffer <= r2) + self._tree_n])
        return found


def _squares(points: np.ndarray, query) -> np.ndarray:
    """Squared distances from ``query``, summed x, y, z in that order (einsum's order depends
    on numpy's build: one numpy sums (x + z) + y)."""
    d = points - query
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    return x * x + y * y + z * z


def kdtree_class() -> type:
    """scipy's ``cKDTree``, imported on first use: ``planning.solve`` calls this before its
    deadline starts, since the import (0.25 s warm, 0.9 s from a fresh install's cold files) is
    no part of a search and ate most of a 1 s budget (a fresh install's first search had 0.1 s
    of it: 61 samples)."""
    from scipy.spatial import cKDTree

    return cKDTree

