"""A search tree with costs that stay consistent when edges are rewired."""

from __future__ import annotations

import numpy as np

from .neighbors import NearestNeighbors


class Tree:
    """Nodes in R^3 with a parent (-1 for the root), a cost-to-come and children lists.

    ``rewire`` moves a node under a new parent and lowers the cost of its whole subtree by the
    same amount, so ``cost[i] == cost[parent[i]] + |pos[i] - pos[parent[i]]|`` always holds.
    """

    def __init__(self, root, capacity: int = 1024):
        self.nn = NearestNeighbors(capacity)
        self._parent = np.empty(capacity, dtype=np.int64)
        self._cost = np.empty(capacity)
        self.children: list[list[int]] = []
        self.add(root, -1, 0.0)

    @property
    def n(self) -> int:
        return self.nn.n

    @property
    def pos(self) -> np.ndarray:
        return self.nn.points

    @property
    def parent(self) -> np.ndarray:
        return self._parent[: self.n]

    @property
    def cost(self) -> np.ndarray:
        return self._cost[: self.n]

    def add(self, point, parent: int, cost: float) -> int:
        index = self.nn.add(point)
        if index == len(self._parent):
            self._parent = np.resize(self._parent, 2 * index)
            self._cost = np.resize(self._cost, 2 * index)
        self._parent[index] = parent
        self._cost[index] = cost
        self.children.append([])
        if parent >= 0:
            self.children[parent].append(index)
        return index

    def rewire(self, node: int, new_parent: int, new_cost: float) -> None:
        """Make ``new_parent`` the parent of ``node`` at ``new_cost``; update the subtree."""
        old_parent = int(self._parent[node])
        if old_parent >= 0:
            self.children[old_parent].remove(node)
        self.children[new_parent].append(node)
        self._parent[node] = new_parent
        delta = self._cost[node] - new_cost
        stack = [node]
        while stack:
            i = stack.pop()
            self._cost[i] -= delta
            stack.extend(self.children[i])

    def path_to(self, node: int) -> np.ndarray:
        """Positions from the root to ``node``."""
        return path_to(self.pos, self._parent, node)


def path_to(positions: np.ndarray, parents: np.ndarray, node: int) -> np.ndarray:
    """Positions from the root to ``node`` of the tree given by its nodes' positions and
    parents (-1 for the root)."""
    chain = []
    while node >= 0:
        chain.append(node)
        node = int(parents[node])
    return positions[chain[::-1]].copy()
