"""Yaw profiles: constant, or turning smoothly to face the direction of travel.

``follow``: at each knot the yaw aims along the next straight leg of the path; over each segment
it turns from one knot's heading to the next with a quintic smootherstep (zero rate and yaw
acceleration at both ends), so yaw is C2 and never turns more than it must (headings unwrapped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

YAW_MODES = ("constant", "follow")


@dataclass(frozen=True)
class YawProfile:
    """Yaw at the knots; ``evaluate`` blends between them (radians, world frame, about z)."""

    knots: np.ndarray
    values: np.ndarray

    @classmethod
    def constant(cls, knots: np.ndarray, yaw: float = 0.0) -> YawProfile:
        return cls(np.asarray(knots, float), np.full(len(knots), float(yaw)))

    @classmethod
    def follow(cls, knots: np.ndarray, waypoints: np.ndarray, min_leg: float = 1e-6) -> YawProfile:
        """Knot k faces along leg k (the last knot keeps the last leg's heading); legs that are
        (nearly) vertical keep the previous heading."""
        legs = np.diff(np.asarray(waypoints, float)[:, :2], axis=0)
        headings = np.arctan2(legs[:, 1], legs[:, 0])
        flat = np.linalg.norm(legs, axis=1) < min_leg
        previous = 0.0
        if not flat.all():
            previous = headings[np.flatnonzero(~flat)[0]]
        for i in range(len(headings)):
            if flat[i]:
                headings[i] = previous
            previous = headings[i]
        return cls(np.asarray(knots, float), np.unwrap(np.r_[headings, headings[-1]]))

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(t, dtype=float), self.knots[0], self.knots[-1])
        seg = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, len(self.knots) - 2)
        span = self.knots[seg + 1] - self.knots[seg]
        u = np.where(span > 0, (t - self.knots[seg]) / np.where(span > 0, span, 1.0), 1.0)
        s = u**3 * (10 - 15 * u + 6 * u**2)
        ds = 30 * u**2 * (1 - u) ** 2
        delta = self.values[seg + 1] - self.values[seg]
        yaw = self.values[seg] + delta * s
        rate = np.where(span > 0, delta * ds / np.where(span > 0, span, 1.0), 0.0)
        return yaw, rate
