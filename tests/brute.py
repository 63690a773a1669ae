"""Brute-force references for tests: dense sampling and all-pairs box checks, plain numpy."""

from __future__ import annotations

import numpy as np


def brute_inside(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Is each point in any closed box? (points (N,3), boxes (B,3))."""
    inside = np.zeros(len(points), dtype=bool)
    for box_lo, box_hi in zip(lo, hi):
        inside |= np.all((points >= box_lo) & (points <= box_hi), axis=1)
    return inside


def brute_distance(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Euclidean distance from each point to the nearest closed box (0 inside)."""
    best = np.full(len(points), np.inf)
    for box_lo, box_hi in zip(lo, hi):
        gap = np.maximum(np.maximum(box_lo - points, points - box_hi), 0.0)
        best = np.minimum(best, np.sqrt((gap**2).sum(axis=1)))
    return best


def dense_samples(a: np.ndarray, b: np.ndarray, step: float = 1e-3) -> np.ndarray:
    n = int(np.ceil(np.linalg.norm(b - a) / step)) + 1
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def polyline_enters_box(path: np.ndarray, box: np.ndarray, margin: float = 0.0,
                        step: float = 1e-3) -> bool:
    """Whether a sample of the polyline (``step`` apart at most) lies inside the open box
    (xmin, ymin, zmin, xmax, ymax, zmax) grown by ``margin``."""
    samples = np.vstack([dense_samples(a, b, step) for a, b in zip(path[:-1], path[1:])])
    return bool(np.all((samples > box[:3] - margin) & (samples < box[3:] + margin), axis=1).any())


def polyline_collides(world, path: np.ndarray, step: float = 2e-3) -> bool:
    """Dense check of a polyline against the inflated boxes and the shrunk boundary."""
    for a, b in zip(path[:-1], path[1:]):
        samples = dense_samples(a, b, step)
        if brute_inside(samples, world.lo, world.hi).any():
            return True
        if not np.all((samples > world.bound_lo) & (samples < world.bound_hi)):
            return True
    return False


def team_folder_separation(folder, rx: float, rz: float) -> tuple[float, float]:
    """(smallest normalised ellipsoid distance of any pair at any flown step, largest goal
    error) of a team folder, from each drone's written ``mission.npz`` alone: every step of
    every drone's own clock, each drone held at its last state after its flight ended, a plain
    double loop over the pairs."""
    import json
    from pathlib import Path

    folder = Path(folder)
    names = [row["name"] for row in json.loads((folder / "report.json").read_text())["drones"]]
    flights = []
    for name in names:
        with np.load(folder / name / "mission.npz") as arrays:
            flights.append((arrays["t"], arrays["pos"], arrays["goal"]))
    clock = np.unique(np.concatenate([t for t, _, _ in flights]))
    held = []
    for t, pos, _ in flights:
        index = np.clip(np.searchsorted(t, clock, side="right") - 1, 0, len(t) - 1)
        held.append(pos[index])
    best = np.inf
    for i in range(len(held)):
        for j in range(i + 1, len(held)):
            gap = held[i] - held[j]
            d = np.sqrt((gap[:, 0] ** 2 + gap[:, 1] ** 2) / rx**2 + gap[:, 2] ** 2 / rz**2)
            best = min(best, float(d.min()))
    goal_error = max(float(np.linalg.norm(pos[-1] - goal)) for _, pos, goal in flights)
    return best, goal_error
