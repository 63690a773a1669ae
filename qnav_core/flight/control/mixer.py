"""Thrust and body torques to rotor speeds, through the allocation matrix, with priorities.

When the rotors cannot deliver everything, the mixer gives up yaw first (the slowest, least
needed axis), then collective thrust (shifted so that roll and pitch still fit), and only then
scales roll and pitch: thrust and roll/pitch win over yaw, as in PX4's mixer.
"""

from __future__ import annotations

import math

import numpy as np

from ...vehicles import Vehicle


class Mixer:
    def __init__(self, vehicle: Vehicle):
        self.kf = vehicle.k_f
        self.f_min = vehicle.k_f * vehicle.rotor_speed_min**2
        self.f_max = vehicle.k_f * vehicle.rotor_speed_max**2
        inverse = np.linalg.inv(vehicle.allocation())  # [T, tx, ty, tz] -> rotor thrusts
        self.columns = [[float(v) for v in inverse[:, j]] for j in range(4)]
        self.yaw_limited = False
        self.thrust_limited = False
        self.saturated = False

    def _fits(self, f: list[float]) -> bool:
        return all(self.f_min - 1e-12 <= v <= self.f_max + 1e-12 for v in f)

    def rotor_thrusts(self, thrust: float, torque) -> list[float]:
        c_t, c_x, c_y, c_z = self.columns
        tx, ty, tz = torque
        rp = [c_t[i] * thrust + c_x[i] * tx + c_y[i] * ty for i in range(4)]
        yaw = [c_z[i] * tz for i in range(4)]
        self.yaw_limited = self.thrust_limited = False
        full = [rp[i] + yaw[i] for i in range(4)]
        if self._fits(full):
            self.saturated = False
            return full
        self.saturated = True
        if self._fits(rp):
            # Largest share of the yaw torque that still fits (each rotor a linear bound).
            share = 1.0
            for i in range(4):
                if yaw[i] > 0:
                    share = min(share, (self.f_max - rp[i]) / yaw[i])
                elif yaw[i] < 0:
                    share = min(share, (self.f_min - rp[i]) / yaw[i])
            self.yaw_limited = True
            return [rp[i] + max(share, 0.0) * yaw[i] for i in range(4)]
        # Roll and pitch alone do not fit: drop yaw, shift the collective so the spread fits.
        self.yaw_limited = self.thrust_limited = True
        low, high = min(rp), max(rp)
        spread = high - low
        room = self.f_max - self.f_min
        if spread <= room:
            shift = (self.f_min - low) if low < self.f_min else (self.f_max - high)
            return [v + shift for v in rp]
        # Even the roll/pitch spread is too wide: scale it about the middle of the range.
        middle = 0.5 * (self.f_min + self.f_max)
        mean = sum(rp) / 4.0
        scale = room / spread
        return [middle + (v - mean) * scale for v in rp]

    def rotor_speeds(self, thrust: float, torque) -> list[float]:
        lo, hi = self.f_min, self.f_max
        kf = self.kf
        return [math.sqrt(min(max(f, lo), hi) / kf) for f in self.rotor_thrusts(thrust, torque)]
