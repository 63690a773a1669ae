"""Vehicle parameters: one data file (``vehicles.toml``) holding every drone, with sources.

The default is the DJI Tello: the course's drone, for which qnav's maps, default margin
(``world.default_margin``: its ``half_size`` plus a safety distance) and the Tello export are
made. Its constants are derived from its specifications (the file shows the arithmetic); the
Crazyflie 2.0's are measured (Forster 2015, via RotorPy), which is why the simulator is
cross-checked against RotorPy on the Crazyflie.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from ..base.errors import OptionsError

DATA_FILE = Path(__file__).with_name("vehicles.toml")
DEFAULT_VEHICLE = "tello"
GRAVITY = 9.81
"""m/s^2, standard gravity rounded as in RotorPy: one value for the simulator, the controller
and the trajectory's thrust limit."""


@dataclass(frozen=True)
class Vehicle:
    key: str
    name: str
    source: str
    mass: float
    inertia: np.ndarray
    """(3,) principal moments Ixx, Iyy, Izz, kg m^2 (products of inertia zero)."""
    arm_length: float
    k_f: float
    k_m: float
    motor_time_constant: float
    rotor_speed_min: float
    rotor_speed_max: float
    rotor_positions: np.ndarray
    """(4, 2) x, y of each rotor in the body frame (FLU), metres."""
    rotor_directions: np.ndarray
    body_size: np.ndarray
    half_size: float
    """Radius of the circle around the footprint (the body's reach at any yaw), metres: the one
    source of the drone's size for inflation, escapes and the verdict."""
    drag: np.ndarray

    @property
    def max_thrust(self) -> float:
        return 4.0 * self.k_f * self.rotor_speed_max**2

    @property
    def hover_rotor_speed(self) -> float:
        return float(np.sqrt(self.mass * GRAVITY / (4.0 * self.k_f)))

    def allocation(self) -> np.ndarray:
        """4 x 4 map from rotor thrusts to [collective thrust, tau_x, tau_y, tau_z] (body FLU):
        tau = sum r_i x (0, 0, f_i) + sum dir_i (k_m / k_f) f_i z."""
        x, y = self.rotor_positions[:, 0], self.rotor_positions[:, 1]
        return np.vstack([np.ones(4), y, -x, self.rotor_directions * self.k_m / self.k_f])

    def rotorpy_params(self) -> dict:
        """The same vehicle as a RotorPy ``quad_params`` dict (aerodynamics off)."""
        return {
            "mass": self.mass, "Ixx": self.inertia[0], "Iyy": self.inertia[1],
            "Izz": self.inertia[2], "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0, "num_rotors": 4,
            "rotor_pos": {f"r{i + 1}": np.r_[self.rotor_positions[i], 0.0] for i in range(4)},
            "rotor_directions": self.rotor_directions.copy(), "rI": np.zeros(3),
            "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "k_eta": self.k_f, "k_m": self.k_m,
            "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
            "tau_m": self.motor_time_constant, "rotor_speed_min": self.rotor_speed_min,
            "rotor_speed_max": self.rotor_speed_max, "motor_noise_std": 0.0,
        }


@cache
def _table() -> dict:
    with open(DATA_FILE, "rb") as handle:
        return tomllib.load(handle)


def vehicle_names() -> list[str]:
    return sorted(_table())


def load_vehicle(key: str = DEFAULT_VEHICLE) -> Vehicle:
    table = _table()
    if key not in table:
        raise OptionsError(f"unknown drone {key!r} (known: {', '.join(vehicle_names())})")
    entry = table[key]
    arrays = {"inertia", "rotor_positions", "rotor_directions", "body_size", "drag"}
    fields = {k: (np.array(v, dtype=float) if k in arrays else v) for k, v in entry.items()}
    return Vehicle(key=key, **fields)
