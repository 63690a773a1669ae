"""How far apart two drones of a team must stay: a downwash ellipsoid around each drone.

A quadrotor's downwash reaches much further below it than its body does sideways, so the region
another drone must not enter is an ellipsoid, horizontal radius ``rx`` (= ry) and vertical
``rz`` (Preiss et al., "Crazyswarm: a large nano-quadcopter swarm", ICRA 2017, flew 49
Crazyflies at 0.12, 0.12, 0.30 m; Hönig et al., "Trajectory Planning for Quadrotor Swarms",
IEEE T-RO 2018, the same shape). Frames and units: world frame, z up, metres, seconds.

The normalised distance of two centres is ``d = sqrt((dx² + dy²) / rx² + dz² / rz²)``: below 1,
one drone is inside the other's ellipsoid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.errors import OptionsError
from ..vehicles import Vehicle

DEFAULT_CLEARANCE_M = 0.03
"""Added to twice the larger half-size for the default ``rx`` (issue 28): 3 cm between two
bodies, so that the Crazyflie's default is 2 x 0.065 + 0.03 = 0.16 m."""

VERTICAL_RATIO = 2.5
"""``rz / rx`` by default: the Crazyswarm's 0.30 / 0.12 (Preiss et al. 2017); the Crazyflie's
default rz = 2.5 x 0.16 = 0.40 m."""

PAIR_CHUNK = 2_000_000
"""Most (sample, pair) differences held at once by ``closest_pair`` (48 MB of float64 x 3)."""


@dataclass(frozen=True)
class Separation:
    """The ellipsoid's radii, metres: horizontal ``rx`` (= ry) and vertical ``rz``."""

    rx: float
    rz: float

    @classmethod
    def default(cls, vehicles: list[Vehicle]) -> Separation:
        """rx = 2 x the larger half-size + ``DEFAULT_CLEARANCE_M``, rz = ``VERTICAL_RATIO`` rx."""
        rx = 2.0 * max(v.half_size for v in vehicles) + DEFAULT_CLEARANCE_M
        return cls(rx, VERTICAL_RATIO * rx)

    @classmethod
    def chosen(cls, given: tuple[float, float] | None, vehicles: list[Vehicle]) -> Separation:
        """``--separation RX RZ`` if given (checked by ``of``), else the default: what check
        and fly use alike."""
        return cls.default(vehicles) if given is None else cls.of(*given, vehicles)

    @classmethod
    def of(cls, rx: float, rz: float, vehicles: list[Vehicle]) -> Separation:
        """A chosen ellipsoid; OptionsError below the bodies' size: two bodies side by side
        reach 2 x the larger half-size apart, one above the other the larger body height."""
        floor_x = 2.0 * max(v.half_size for v in vehicles)
        floor_z = max(float(v.body_size[2]) for v in vehicles)
        for name, value, floor in (("rx", rx, floor_x), ("rz", rz, floor_z)):
            if not np.isfinite(value) or value < floor:
                raise OptionsError(f"--separation: {name} {value:g} m is below the bodies' size,"
                                   f" {floor:g} m")
        return cls(float(rx), float(rz))

    @property
    def radii(self) -> np.ndarray:
        """(3,) the half-sizes along x, y, z."""
        return np.array([self.rx, self.rx, self.rz])

    def distance(self, a, b) -> np.ndarray:
        """Normalised distance between centres ``a`` and ``b`` (broadcast over leading axes)."""
        diff = (np.asarray(a, float) - np.asarray(b, float)) / self.radii
        return np.sqrt(np.sum(diff**2, axis=-1))

    def to_dict(self) -> dict:
        return {"rx_m": self.rx, "ry_m": self.rx, "rz_m": self.rz}


@dataclass(frozen=True)
class ClosestPair:
    """The two drones (indices into the team) that came closest, when, and how close (d)."""

    first: int
    second: int
    t: float
    d: float


def closest_pair(t: np.ndarray, pos: np.ndarray, separation: Separation) -> ClosestPair | None:
    """The pair of drones with the smallest normalised distance over every sample.

    ``t``: (N,) the common clock; ``pos``: (N, K, 3) every drone's position at each sample.
    Vectorised over pairs and samples (in chunks of ``PAIR_CHUNK``). None for fewer than two
    drones. Ties go to the earliest sample, then the first pair in (i < j) order."""
    t = np.asarray(t, float)
    pos = np.asarray(pos, float)
    n, k = pos.shape[:2]
    if k < 2 or n == 0:
        return None
    first, second = np.triu_indices(k, 1)
    scaled = pos / separation.radii
    rows = max(1, PAIR_CHUNK // len(first))
    best = (np.inf, 0, 0)
    for start in range(0, n, rows):
        block = scaled[start : start + rows]
        d2 = np.sum((block[:, first] - block[:, second]) ** 2, axis=-1)  # (rows, P)
        at = int(np.argmin(d2))
        if d2.flat[at] < best[0]:
            best = (float(d2.flat[at]), start + at // len(first), at % len(first))
    d2, sample, pair = best
    return ClosestPair(int(first[pair]), int(second[pair]), float(t[sample]), float(np.sqrt(d2)))


def common_clock(times: list[np.ndarray], positions: list[np.ndarray]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Every drone's positions on one clock: the flights share a rate and start at t = 0; the
    longest one's times are the clock, and a drone whose flight ended stays at its last state.
    Returns ``(t (N,), pos (N, K, 3))``."""
    longest = int(np.argmax([len(t) for t in times]))
    clock = np.asarray(times[longest], float)
    out = np.empty((len(clock), len(positions), 3))
    for k, (t, p) in enumerate(zip(times, positions, strict=True)):
        m = len(t)
        if m and not np.allclose(t, clock[:m], rtol=0.0, atol=1e-9):
            raise ValueError(f"flight {k} is not on the common clock (another rate or start)")
        out[:m, k] = p
        out[m:, k] = p[-1]
    return clock, out
