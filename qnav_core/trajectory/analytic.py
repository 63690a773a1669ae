"""Analytic references for tuning and tests, with the ``Trajectory`` interface (``duration``,
``evaluate``, ``update``).

``Helix``: the bundled helix, radius 1 m, pitch 0.5 m a turn, 3 turns, 1 m/s along the path,
starting and ending at rest (the speed ramps up and down with a smootherstep over ``ramp_s``, so
the drone starts from hover); analytic derivatives up to snap.
``Setpoint``: hold a position and yaw (a step input when it differs from where the drone is).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .polynomial import FlatOutputs


@dataclass(frozen=True)
class Helix:
    radius: float = 1.0
    pitch: float = 0.5
    turns: float = 3.0
    speed: float = 1.0
    ramp_s: float = 1.0
    center: tuple = (0.0, 0.0, 1.0)
    """Centre of the helix's first turn; it starts at center + (radius, 0, 0)."""

    @property
    def length(self) -> float:
        return self.turns * math.hypot(2 * math.pi * self.radius, self.pitch)

    @property
    def duration(self) -> float:
        # Each ramp covers half its time's worth of cruise distance.
        return self.length / self.speed + self.ramp_s

    def _arc(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """Arc length and its first four time derivatives."""
        v, tr, total = self.speed, self.ramp_s, self.duration
        s = np.empty((5, len(t)))

        def ramp(u: np.ndarray) -> tuple:  # smootherstep S(u), its integral and derivatives
            return (u**6 - 3 * u**5 + 2.5 * u**4, 6 * u**5 - 15 * u**4 + 10 * u**3,
                    30 * u**4 - 60 * u**3 + 30 * u**2, 120 * u**3 - 180 * u**2 + 60 * u,
                    360 * u**2 - 360 * u + 60)

        t = np.clip(t, 0.0, total)
        up = t < tr
        down = t > total - tr
        cruise = ~(up | down)
        u = t[up] / tr
        i, s0, s1, s2, s3 = ramp(u)
        s[:, up] = np.stack([v * tr * i, v * s0, v * s1 / tr, v * s2 / tr**2, v * s3 / tr**3])
        s[0, cruise] = v * tr / 2 + v * (t[cruise] - tr)
        s[1, cruise] = v
        s[2:, cruise] = 0.0
        u = (total - t[down]) / tr
        i, s0, s1, s2, s3 = ramp(u)
        s[:, down] = np.stack([self.length - v * tr * i, v * s0, -v * s1 / tr, v * s2 / tr**2,
                               -v * s3 / tr**3])
        return tuple(s)

    def evaluate(self, t) -> FlatOutputs:
        scalar = np.ndim(t) == 0
        times = np.atleast_1d(np.asarray(t, dtype=float))
        per_radian = math.hypot(self.radius, self.pitch / (2 * math.pi))
        s, s1, s2, s3, s4 = self._arc(times)
        th, t1, t2, t3, t4 = (a / per_radian for a in (s, s1, s2, s3, s4))
        r, c = self.radius, self.pitch / (2 * math.pi)
        cos, sin = np.cos(th), np.sin(th)
        zero = np.zeros_like(th)
        d1 = np.stack([-r * sin, r * cos, np.full_like(th, c)], axis=1)
        d2 = np.stack([-r * cos, -r * sin, zero], axis=1)
        d3 = np.stack([r * sin, -r * cos, zero], axis=1)
        d4 = np.stack([r * cos, r * sin, zero], axis=1)
        col = lambda a: a[:, None]  # noqa: E731
        pos = np.stack([r * cos, r * sin, c * th], axis=1) + np.asarray(self.center)
        vel = d1 * col(t1)
        acc = d2 * col(t1**2) + d1 * col(t2)
        jerk = d3 * col(t1**3) + 3 * d2 * col(t1 * t2) + d1 * col(t3)
        snap = (d4 * col(t1**4) + 6 * d3 * col(t1**2 * t2) + d2 * col(3 * t2**2 + 4 * t1 * t3)
                + d1 * col(t4))
        out = FlatOutputs(times, pos, vel, acc, jerk, snap, zero, zero.copy())
        return out.single() if scalar else out

    def update(self, t: float) -> dict:
        """RotorPy's trajectory interface."""
        return self.evaluate(float(t)).rotorpy()


@dataclass(frozen=True)
class Setpoint:
    position: tuple = (0.0, 0.0, 1.0)
    yaw: float = 0.0
    duration: float = 5.0
    start: tuple | None = None
    """Where the flight begins (hover); default the setpoint itself."""

    def evaluate(self, t) -> FlatOutputs:
        scalar = np.ndim(t) == 0
        times = np.atleast_1d(np.asarray(t, dtype=float))
        n = len(times)
        pos = np.tile(np.asarray(self.position, dtype=float), (n, 1))
        if self.start is not None:
            pos[times <= 0.0] = self.start
        zeros = np.zeros((n, 3))
        yaw = np.where(times <= 0.0, 0.0, self.yaw) if self.start is not None else np.full(n, self.yaw)
        out = FlatOutputs(times, pos, zeros, zeros, zeros, zeros, yaw, np.zeros(n))
        return out.single() if scalar else out
