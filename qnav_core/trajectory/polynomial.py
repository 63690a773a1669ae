"""Piecewise polynomial trajectories: the ``Trajectory`` object and its vectorised evaluation.

Frames and units: world frame, z up; metres, seconds, radians. Segment ``i`` spans
``[knots[i], knots[i+1]]`` and is a polynomial in the local time ``tau = t - knots[i]`` with
coefficients in ascending powers (``coeffs[i, axis, k]`` multiplies ``tau**k``), the form the
Crazyflie's trajectory format also uses. Outside ``[0, duration]`` the trajectory holds its end
states (zero velocity and higher derivatives), so a controller can track it past the end.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import factorial

import numpy as np

from .yaw import YawProfile

DEGREE = 7
N_COEFFS = DEGREE + 1


def derivative_coeffs(coeffs: np.ndarray, order: int) -> np.ndarray:
    """Coefficients (..., N_COEFFS) of the ``order``-th derivative, same layout, zero padded."""
    k = np.arange(N_COEFFS)
    falling = np.array([factorial(i) // factorial(i - order) if i >= order else 0 for i in k])
    out = np.zeros_like(coeffs)
    out[..., : N_COEFFS - order] = (coeffs * falling)[..., order:]
    return out


def horner(coeffs: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Evaluate polynomials (N, ..., C) at local times (N,), ascending powers."""
    result = coeffs[..., -1].copy()
    shape = (len(tau),) + (1,) * (coeffs.ndim - 2)
    t = tau.reshape(shape)
    for k in range(coeffs.shape[-1] - 2, -1, -1):
        result = result * t + coeffs[..., k]
    return result


@dataclass(frozen=True)
class FlatOutputs:
    """The flat outputs at sample times: position and its derivatives (N, 3), yaw and rate (N,)."""

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    jerk: np.ndarray
    snap: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray

    def single(self) -> FlatOutputs:
        """The first sample without the sample axis (for a scalar time)."""
        return FlatOutputs(*(np.asarray(v)[0] for v in self.__dict__.values()))

    def rotorpy(self) -> dict:
        """RotorPy's flat-output dict of a single sample."""
        return {"x": self.pos, "x_dot": self.vel, "x_ddot": self.acc, "x_dddot": self.jerk,
                "x_ddddot": self.snap, "yaw": float(self.yaw), "yaw_dot": float(self.yaw_rate)}


@dataclass(frozen=True)
class Trajectory:
    """A minimum-snap (or any degree-7 piecewise) trajectory through ``waypoints``."""

    knots: np.ndarray
    """(M + 1,) segment start times, from 0 to ``duration``."""
    coeffs: np.ndarray
    """(M, 3, 8) ascending-power coefficients in each segment's local time."""
    waypoints: np.ndarray
    """(M + 1, 3) the points the trajectory passes at the knots."""
    yaw_profile: YawProfile
    snap_cost: float = 0.0
    """Integral of squared snap over the trajectory, summed over axes (m^2 / s^7)."""
    info: dict = field(default_factory=dict)
    """How it was made: time allocation, scaling, repairs (for reports)."""

    def __post_init__(self) -> None:
        derivs = [derivative_coeffs(self.coeffs, order) for order in range(5)]
        object.__setattr__(self, "_derivs", np.stack(derivs))  # (5, M, 3, 8)

    @property
    def duration(self) -> float:
        return float(self.knots[-1])

    @property
    def durations(self) -> np.ndarray:
        return np.diff(self.knots)

    @property
    def n_segments(self) -> int:
        return len(self.coeffs)

    def leading_hold(self) -> tuple[int, float]:
        """How many leading pieces hold still at the first waypoint (every coefficient zero but
        the constant, which is that waypoint), and how long they last (s): a team's start delay
        (``team.run.delayed``), which an export keeps where its format cannot hold the piece."""
        moving = np.any(self.coeffs[:, :, 1:] != 0.0, axis=(1, 2)) | np.any(
            self.coeffs[:, :, 0] != self.waypoints[0], axis=1)
        count = int(np.argmax(moving)) if moving.any() else self.n_segments
        return count, float(self.knots[count])

    def evaluate(self, t) -> FlatOutputs:
        """Flat outputs at time(s) ``t`` (a scalar gives arrays without the sample axis)."""
        scalar = np.ndim(t) == 0
        times = np.atleast_1d(np.asarray(t, dtype=float))
        clamped = np.clip(times, 0.0, self.duration)
        seg = np.clip(np.searchsorted(self.knots, clamped, side="right") - 1, 0, self.n_segments - 1)
        tau = clamped - self.knots[seg]
        values = [horner(self._derivs[order][seg], tau) for order in range(5)]
        outside = (times < 0.0) | (times > self.duration)
        for order in range(1, 5):
            values[order][outside] = 0.0
        yaw, yaw_rate = self.yaw_profile.evaluate(times)
        out = FlatOutputs(times, *values, yaw, yaw_rate)
        return out.single() if scalar else out

    def positions(self, t) -> np.ndarray:
        """(N, 3) positions only at times ``t`` (``evaluate(t).pos``, a fifth of the work:
        a team's separation checks need nothing else)."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        clamped = np.clip(times, 0.0, self.duration)
        seg = np.clip(np.searchsorted(self.knots, clamped, side="right") - 1, 0, self.n_segments - 1)
        return horner(self.coeffs[seg], clamped - self.knots[seg])

    def sample(self, rate_hz: float = 100.0) -> FlatOutputs:
        """Evenly spaced samples from 0 to ``duration`` inclusive, at least ``rate_hz``. The
        last rate's samples are kept, read-only: a kept re-plan's mission shares this
        trajectory, and its drawing then finds the very arrays it drew (the city's sampling
        took 6-8 ms of each re-plan)."""
        kept = self.__dict__.get("_sampled")
        if kept is not None and kept[0] == rate_hz:
            return kept[1]
        n = max(2, int(np.ceil(self.duration * rate_hz)) + 1)
        samples = self.evaluate(np.linspace(0.0, self.duration, n))
        for values in samples.__dict__.values():
            values.setflags(write=False)
        object.__setattr__(self, "_sampled", (rate_hz, samples))
        return samples

    def __getstate__(self) -> dict:
        """Pickled without the kept samples (a process pool's result: the arrays it can make)."""
        state = dict(self.__dict__)
        state.pop("_sampled", None)
        return state

    def update(self, t: float) -> dict:
        """RotorPy's trajectory interface: a dict of flat outputs at time ``t``."""
        return self.evaluate(float(t)).rotorpy()


def chain(pieces: list[Trajectory]) -> Trajectory:
    """Trajectories flown one after the other, each starting where (and when) the one before
    ends, at rest (``build_trajectory``'s pieces start and end at rest): one Trajectory whose
    knots, coefficients, waypoints and yaw values are the pieces' in turn."""
    if len(pieces) == 1:
        return pieces[0]
    offsets = np.cumsum([0.0] + [p.duration for p in pieces[:-1]])
    knots = np.concatenate([pieces[0].knots[:1]]
                           + [p.knots[1:] + t0 for p, t0 in zip(pieces, offsets)])
    waypoints = np.vstack([pieces[0].waypoints[:1]] + [p.waypoints[1:] for p in pieces])
    yaw = YawProfile(knots, np.concatenate([pieces[0].yaw_profile.values[:1]]
                                           + [p.yaw_profile.values[1:] for p in pieces]))
    info = {**pieces[0].info, "rest_stops": len(pieces) - 1,
            "repair_rounds": max(p.info.get("repair_rounds", 0) for p in pieces),
            "inserted_waypoints": sum(p.info.get("inserted_waypoints", 0) for p in pieces)}
    if all("allocated_s" in p.info for p in pieces):
        info["allocated_s"] = np.concatenate([p.info["allocated_s"] for p in pieces])
    return Trajectory(knots, np.vstack([p.coeffs for p in pieces]), waypoints, yaw,
                      float(sum(p.snap_cost for p in pieces)), info)
