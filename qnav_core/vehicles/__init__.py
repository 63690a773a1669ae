"""Vehicle parameters: one data file (``vehicles.toml``) holding every drone, with sources.

The default is the DJI Tello: the course's drone, for which qnav's maps, default margin
(``world.margins.default_margin``: its ``half_size`` plus a safety distance) and the Tello export are
made. Its constants are derived from its specifications (the file shows the arithmetic); the
Crazyflie 2.0's are measured (Forster 2015, via RotorPy), which is why the simulator is
cross-checked against RotorPy on the Crazyflie.

A drone is one table of the file, its ``limits`` (what its trajectory may ask and its controller
may command) included, so that any quadrotor is one entry; every value is checked when it is
loaded (``VehicleError``: ``vehicles.toml: [name] key: problem``, one line).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from ..base.errors import OptionsError, QnavError

DATA_FILE = Path(__file__).with_name("vehicles.toml")
DEFAULT_VEHICLE = "tello"
GRAVITY = 9.81
"""m/s^2, standard gravity rounded as in RotorPy: one value for the simulator, the controller
and the trajectory's thrust limit."""


class VehicleError(QnavError):
    """A drone's table in vehicles.toml that cannot be flown: ``FILE: [name] key: problem``."""


@dataclass(frozen=True)
class VehicleLimits:
    """What may be asked of one drone: by its trajectory (what is planned for) and by its
    cascaded controller (what it commands), each in the units its name says."""

    trajectory_tilt_max_deg: float
    """Angle between the thrust direction (a + g) and world z a trajectory may ask, degrees."""
    trajectory_thrust_accel_max: float
    """|a + g| a trajectory may ask, m/s^2 (thrust per unit mass; above g, or no hover)."""
    command_accel_max: float
    """The controller's acceleration command cap, m/s^2."""
    command_tilt_max_deg: float
    """The controller's tilt command cap, degrees."""
    command_rate_max: float
    """The controller's body-rate command cap, rad/s."""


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
    limits: VehicleLimits
    tracking_allowance: float = 0.03
    """Room planned beyond the judged margin for this drone's tracking error, metres
    (``world.margins``: the path keeps all of it, the trajectory's curve half)."""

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
def _table(path: Path = DATA_FILE) -> dict:
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as err:
        raise VehicleError(f"{path.name}: {err}") from None


def vehicle_names(path: Path = DATA_FILE) -> list[str]:
    return sorted(_table(path))


def load_vehicle(key: str = DEFAULT_VEHICLE, path: Path = DATA_FILE) -> Vehicle:
    """The drone ``key`` of ``path``, every value checked (``VehicleError`` names the first
    that is wrong); OptionsError for a drone the file does not have."""
    table = _table(path)
    if key not in table:
        raise OptionsError(f"unknown drone {key!r} (known: {', '.join(vehicle_names(path))})")
    check = _Check(f"{path.name}: [{key}]", table[key])
    limits = _Check(f"{path.name}: [{key}.limits]", check.table("limits"))
    speed_min = check.at_least("rotor_speed_min", 0.0)
    vehicle = Vehicle(
        key=key, name=check.text("name"), source=check.text("source"),
        mass=check.positive("mass"), inertia=check.positive("inertia", (3,)),
        arm_length=check.positive("arm_length"), k_f=check.positive("k_f"),
        k_m=check.positive("k_m"), motor_time_constant=check.positive("motor_time_constant"),
        rotor_speed_min=speed_min, rotor_speed_max=check.above("rotor_speed_max", speed_min),
        rotor_positions=check.number("rotor_positions", (4, 2)),
        rotor_directions=check.signs("rotor_directions"),
        body_size=check.positive("body_size", (3,)), half_size=check.positive("half_size"),
        drag=check.at_least("drag", 0.0, (3,)),
        tracking_allowance=check.at_least("tracking_allowance", 0.0),
        limits=VehicleLimits(
            trajectory_tilt_max_deg=limits.angle("trajectory_tilt_max_deg"),
            trajectory_thrust_accel_max=limits.above("trajectory_thrust_accel_max", GRAVITY,
                                                     "g, or it cannot hover"),
            command_accel_max=limits.positive("command_accel_max"),
            command_tilt_max_deg=limits.angle("command_tilt_max_deg"),
            command_rate_max=limits.positive("command_rate_max"),
        ),
    )
    for part in (check, limits):
        part.refuse_unknown()
    return vehicle


class _Check:
    """Reads one table's values, each checked, and finally refuses keys it never read."""

    def __init__(self, where: str, table: object):
        if not isinstance(table, dict):
            raise VehicleError(f"{where}: not a table")
        self.where, self.values, self.read = where, table, set()

    def _get(self, key: str) -> object:
        if key not in self.values:
            raise VehicleError(f"{self.where}: missing {key}")
        self.read.add(key)
        return self.values[key]

    def fail(self, key: str, problem: str) -> VehicleError:
        return VehicleError(f"{self.where} {key}: {problem}")

    def table(self, key: str) -> dict:
        return self._get(key)

    def text(self, key: str) -> str:
        value = self._get(key)
        if not isinstance(value, str) or not value.strip():
            raise self.fail(key, f"{value!r} is not a text")
        return value

    def number(self, key: str, shape: tuple[int, ...] = ()) -> float | np.ndarray:
        value = self._get(key)
        flat = np.ravel(np.array(value, dtype=object))
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in flat):
            raise self.fail(key, f"{value!r} is not {'a number' if not shape else 'numbers'}")
        array = np.array(value, dtype=float)
        if array.shape != shape:
            raise self.fail(key, f"expected {'a number' if not shape else f'shape {shape}'},"
                                 f" got {'a number' if not array.shape else f'shape {array.shape}'}")
        if not np.isfinite(array).all():
            raise self.fail(key, f"{value!r} is not finite")
        return float(array) if not shape else array

    def above(self, key: str, bound: float, what: str = "", shape: tuple[int, ...] = ()
              ) -> float | np.ndarray:
        value = self.number(key, shape)
        if not np.all(np.asarray(value) > bound):
            raise self.fail(key, f"{_shown(value)} must be > {what or f'{bound:g}'}")
        return value

    def positive(self, key: str, shape: tuple[int, ...] = ()) -> float | np.ndarray:
        return self.above(key, 0.0, "", shape)

    def at_least(self, key: str, bound: float, shape: tuple[int, ...] = ()) -> float | np.ndarray:
        value = self.number(key, shape)
        if not np.all(np.asarray(value) >= bound):
            raise self.fail(key, f"{_shown(value)} must be >= {bound:g}")
        return value

    def angle(self, key: str) -> float:
        value = self.positive(key)
        if not value < 90.0:
            raise self.fail(key, f"{value:g} must be below 90 degrees")
        return value

    def signs(self, key: str) -> np.ndarray:
        value = self.number(key, (4,))
        if not np.all(np.abs(value) == 1.0):
            raise self.fail(key, f"{_shown(value)}: each rotor turns +1 or -1")
        return value

    def refuse_unknown(self) -> None:
        """A key never read is a typo, not something to ignore."""
        unknown = sorted(set(self.values) - self.read)
        if unknown:
            raise VehicleError(f"{self.where}: unknown key {unknown[0]}")


def _shown(value: float | np.ndarray) -> str:
    return f"{value:g}" if np.ndim(value) == 0 else str(np.asarray(value).tolist())
