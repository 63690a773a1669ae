"""The cascaded PID controller of the original work, PX4-style.

Frames: world z up, body FLU; quaternions (w, x, y, z) body to world.

1. position loop: PID on the position error gives a velocity correction;
2. velocity loop: reference = desired velocity (feed-forward) + correction; PID gives an
   acceleration, plus the desired acceleration as feed-forward; clamped to the acceleration
   limit and to the tilt limit (horizontal acceleration at most tan(tilt) (a_z + g));
3. from the acceleration and yaw: collective thrust and the desired attitude (body z along
   a + g, body x as close to the yaw heading as that allows), with body-rate feed-forward from
   the trajectory's jerk (differential flatness) when it is given;
4. attitude loop on the quaternion error gives desired body rates, tilt first and yaw with a
   smaller weight (PX4's reduced attitude); the rate loop (PID) gives an angular acceleration,
   times the inertia plus the gyroscopic term: body torques;
5. the mixer turns thrust and torques into rotor speeds (``mixer.py``).

Gains are normalised (accelerations per metre, angular accelerations per radian), so one gains
file serves drones of different mass and inertia. Integrators clamp (anti-windup) and stop
while their loop's output saturates; derivatives act on the measurement, through a first-order
low-pass filter. The outer loops run at ``outer_rate_hz``, the attitude and rate loops at
``inner_rate_hz``. Everything is plain float arithmetic for speed (see ``dynamics.py``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path

from ...vehicles import GRAVITY, Vehicle
from .mixer import Mixer

GAINS_FILE = Path(__file__).with_name("gains.toml")


@dataclass(frozen=True)
class Gains:
    """Normalised gains and loop settings; ``gains.toml`` holds the tuned values. The commands'
    caps (acceleration, tilt, body rate) are the drone's, in ``vehicles.toml``'s ``limits``."""

    pos_p_xy: float = 1.5
    pos_p_z: float = 1.5
    pos_i: float = 0.0
    pos_i_limit: float = 0.5
    vel_p_xy: float = 4.0
    vel_p_z: float = 4.0
    vel_i: float = 1.0
    vel_i_limit: float = 1.0
    vel_d: float = 0.0
    att_p_xy: float = 8.0
    att_p_z: float = 3.0
    rate_p_xy: float = 20.0
    rate_p_z: float = 8.0
    rate_i: float = 0.0
    rate_i_limit: float = 2.0
    rate_d: float = 0.0
    d_cutoff_hz: float = 30.0
    outer_rate_hz: float = 100.0
    inner_rate_hz: float = 500.0

    @classmethod
    def load(cls, path: Path = GAINS_FILE) -> Gains:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{path}: unknown gain {unknown[0]!r}")
        return cls(**data)

    def to_toml(self) -> str:
        return "".join(f"{f.name} = {getattr(self, f.name)!r}\n" for f in fields(self))

    def with_(self, **changes) -> Gains:
        return replace(self, **changes)


def _clamp(value: float, limit: float) -> float:
    return limit if value > limit else (-limit if value < -limit else value)


class LowPass:
    """First-order low-pass of a derivative taken on the measurement."""

    def __init__(self, cutoff_hz: float, dt: float):
        self.alpha = dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))
        self.dt = dt
        self.last = None
        self.value = 0.0

    def derivative(self, measurement: float) -> float:
        if self.last is not None:
            raw = (measurement - self.last) / self.dt
            self.value += self.alpha * (raw - self.value)
        self.last = measurement
        return self.value


@dataclass
class Reference:
    """What the trajectory asks for at one instant (world frame)."""

    pos: tuple
    vel: tuple = (0.0, 0.0, 0.0)
    acc: tuple = (0.0, 0.0, 0.0)
    jerk: tuple = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    yaw_rate: float = 0.0


class CascadedPID:
    """Call ``update(t, state, reference)`` every inner period; returns rotor-speed commands.
    ``saturation`` records which limits acted (for tests and reports)."""

    def __init__(self, vehicle: Vehicle, gains: Gains | None = None):
        self.vehicle = vehicle
        self.gains = gains or Gains.load()
        self.mixer = Mixer(vehicle)
        g = self.gains
        self.outer_dt = 1.0 / g.outer_rate_hz
        self.inner_dt = 1.0 / g.inner_rate_hz
        self.outer_every = max(1, round(g.inner_rate_hz / g.outer_rate_hz))
        self.ixx, self.iyy, self.izz = (float(v) for v in vehicle.inertia)
        self.reset()

    def reset(self) -> None:
        g = self.gains
        self._tick = 0
        self.pos_int = [0.0, 0.0, 0.0]
        self.vel_int = [0.0, 0.0, 0.0]
        self.rate_int = [0.0, 0.0, 0.0]
        self.vel_filters = [LowPass(g.d_cutoff_hz, self.outer_dt) for _ in range(3)]
        self.rate_filters = [LowPass(g.d_cutoff_hz, self.inner_dt) for _ in range(3)]
        self.thrust = self.vehicle.mass * GRAVITY
        self.q_des = (1.0, 0.0, 0.0, 0.0)
        self.rate_ff = (0.0, 0.0, 0.0)
        self.saturation = {"accel": 0, "tilt": 0, "rate": 0, "mixer_yaw": 0, "mixer_thrust": 0,
                           "pos_integrator": 0, "vel_integrator": 0, "rate_integrator": 0}
        self._accel_saturated = False

    # ------------------------------------------------------------------------ outer loops

    def _outer(self, s: list[float], ref: Reference) -> None:
        g, dt = self.gains, self.outer_dt
        kp_pos = (g.pos_p_xy, g.pos_p_xy, g.pos_p_z)
        kp_vel = (g.vel_p_xy, g.vel_p_xy, g.vel_p_z)
        acc = [0.0, 0.0, 0.0]
        for i in range(3):
            e_p = ref.pos[i] - s[i]
            if g.pos_i and not self._accel_saturated:
                self.pos_int[i] += g.pos_i * e_p * dt
                if abs(self.pos_int[i]) > g.pos_i_limit:
                    self.pos_int[i] = _clamp(self.pos_int[i], g.pos_i_limit)
                    self.saturation["pos_integrator"] += 1
            v_ref = ref.vel[i] + kp_pos[i] * e_p + self.pos_int[i]
            e_v = v_ref - s[3 + i]
            if g.vel_i and not self._accel_saturated:
                self.vel_int[i] += g.vel_i * e_v * dt
                if abs(self.vel_int[i]) > g.vel_i_limit:
                    self.vel_int[i] = _clamp(self.vel_int[i], g.vel_i_limit)
                    self.saturation["vel_integrator"] += 1
            d_meas = self.vel_filters[i].derivative(s[3 + i])  # derivative on measurement
            acc[i] = ref.acc[i] + kp_vel[i] * e_v + self.vel_int[i] - g.vel_d * d_meas
        acc = self._limit_acceleration(acc)
        self._attitude_target(s, acc, ref)

    def _limit_acceleration(self, acc: list[float]) -> list[float]:
        caps = self.vehicle.limits
        self._accel_saturated = False
        # Never ask for less than free fall, nor more than the tilt limit allows sideways.
        acc[2] = max(acc[2], -0.8 * GRAVITY)
        horizontal = math.hypot(acc[0], acc[1])
        limit = math.tan(math.radians(caps.command_tilt_max_deg)) * (acc[2] + GRAVITY)
        if horizontal > limit:
            scale = limit / horizontal
            acc[0] *= scale
            acc[1] *= scale
            self.saturation["tilt"] += 1
            self._accel_saturated = True
        norm = math.sqrt(acc[0] ** 2 + acc[1] ** 2 + acc[2] ** 2)
        if norm > caps.command_accel_max:
            acc = [a * caps.command_accel_max / norm for a in acc]
            self.saturation["accel"] += 1
            self._accel_saturated = True
        return acc

    def _attitude_target(self, s: list[float], acc: list[float], ref: Reference) -> None:
        m = self.vehicle.mass
        fx, fy, fz = m * acc[0], m * acc[1], m * (acc[2] + GRAVITY)
        f_norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        zx, zy, zz = fx / f_norm, fy / f_norm, fz / f_norm
        # Collective thrust: the force's component along the current body z.
        qw, qx, qy, qz = s[6:10]
        bz = (2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
        self.thrust = max(0.0, fx * bz[0] + fy * bz[1] + fz * bz[2])
        # Desired body axes: z along the force, x toward the yaw heading.
        cx, cy = math.cos(ref.yaw), math.sin(ref.yaw)
        yx, yy, yz = zy * 0.0 - zz * cy, zz * cx - zx * 0.0, zx * cy - zy * cx  # z x c
        y_norm = math.sqrt(yx * yx + yy * yy + yz * yz)
        yx, yy, yz = yx / y_norm, yy / y_norm, yz / y_norm
        xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
        self.q_des = _quat_from_axes((xx, xy, xz), (yx, yy, yz), (zx, zy, zz))
        # Body-rate feed-forward from jerk (flatness): h = (m / |f|)(j - (z . j) z).
        j = ref.jerk
        zj = zx * j[0] + zy * j[1] + zz * j[2]
        k = m / f_norm
        hx, hy, hz = k * (j[0] - zj * zx), k * (j[1] - zj * zy), k * (j[2] - zj * zz)
        self.rate_ff = (-(hx * yx + hy * yy + hz * yz), hx * xx + hy * xy + hz * xz,
                        ref.yaw_rate * zz)

    # ------------------------------------------------------------------------ inner loops

    def update(self, t: float, s: list[float], ref: Reference) -> list[float]:
        """Rotor-speed commands for state ``s`` (a dynamics state list) at time ``t``."""
        if self._tick % self.outer_every == 0:
            self._outer(s, ref)
        self._tick += 1
        g, dt, caps = self.gains, self.inner_dt, self.vehicle.limits
        q = tuple(s[6:10])
        ew, ex, ey, ez = _prioritised_error(q, self.q_des, g.att_p_z / g.att_p_xy)
        rates_des = [2.0 * g.att_p_xy * ex + self.rate_ff[0],
                     2.0 * g.att_p_xy * ey + self.rate_ff[1],
                     2.0 * g.att_p_xy * ez + self.rate_ff[2]]
        for i in range(3):
            if abs(rates_des[i]) > caps.command_rate_max:
                rates_des[i] = _clamp(rates_des[i], caps.command_rate_max)
                self.saturation["rate"] += 1
        kp = (g.rate_p_xy, g.rate_p_xy, g.rate_p_z)
        alpha = [0.0, 0.0, 0.0]
        omega = s[10:13]
        for i in range(3):
            e = rates_des[i] - omega[i]
            if g.rate_i and not self.mixer.saturated:
                self.rate_int[i] += g.rate_i * e * dt
                if abs(self.rate_int[i]) > g.rate_i_limit:
                    self.rate_int[i] = _clamp(self.rate_int[i], g.rate_i_limit)
                    self.saturation["rate_integrator"] += 1
            d_meas = self.rate_filters[i].derivative(omega[i])
            alpha[i] = kp[i] * e + self.rate_int[i] - g.rate_d * d_meas
        p, q, r = omega
        ixx, iyy, izz = self.ixx, self.iyy, self.izz
        torque = (ixx * alpha[0] + (izz - iyy) * q * r,
                  iyy * alpha[1] + (ixx - izz) * r * p,
                  izz * alpha[2] + (iyy - ixx) * p * q)
        command = self.mixer.rotor_speeds(self.thrust, torque)
        if self.mixer.yaw_limited:
            self.saturation["mixer_yaw"] += 1
        if self.mixer.thrust_limited:
            self.saturation["mixer_thrust"] += 1
        return command


def _qmul(a, b) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _prioritised_error(q, q_des, yaw_weight: float) -> tuple[float, float, float, float]:
    """Attitude error (body frame) that corrects tilt fully and yaw only by ``yaw_weight`` of
    the way (PX4's AttitudeControl): a large yaw error then never tilts the drone."""
    qw, qx, qy, qz = q
    dw, dx, dy, dz = q_des
    # Body z axes, in the world, of the current and the desired attitude.
    e = (2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
    d = (2 * (dx * dz + dw * dy), 2 * (dy * dz - dw * dx), 1 - 2 * (dx * dx + dy * dy))
    dot = e[0] * d[0] + e[1] * d[1] + e[2] * d[2]
    cross = (e[1] * d[2] - e[2] * d[1], e[2] * d[0] - e[0] * d[2], e[0] * d[1] - e[1] * d[0])
    if dot > -0.99999:
        red = (1.0 + dot, *cross)
        n = math.sqrt(sum(c * c for c in red))
        red = tuple(c / n for c in red)
        q_red = _qmul(red, q)  # the current attitude with only its tilt corrected
    else:
        q_red = q_des  # upside-down target: no meaningful reduced attitude, take it whole
    # The remaining rotation is about body z: keep yaw_weight of it.
    rw, rx, ry, rz = q_red
    mix = _qmul((rw, -rx, -ry, -rz), q_des)
    mw = max(-1.0, min(1.0, mix[0]))
    mz = max(-1.0, min(1.0, mix[3]))
    if mw < 0.0:
        mw, mz = -mw, -mz
    w = min(max(yaw_weight, 0.0), 1.0)
    target = _qmul(q_red, (math.cos(w * math.acos(mw)), 0.0, 0.0, math.sin(w * math.asin(mz))))
    err = _qmul((qw, -qx, -qy, -qz), target)
    if err[0] < 0.0:
        err = tuple(-c for c in err)
    return err


def _quat_from_axes(x, y, z) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of the rotation matrix with columns x, y, z (Shepperd)."""
    r00, r10, r20 = x
    r01, r11, r21 = y
    r02, r12, r22 = z
    trace = r00 + r11 + r22
    if trace > 0.0:
        k = 0.5 / math.sqrt(trace + 1.0)
        return (0.25 / k, (r21 - r12) * k, (r02 - r20) * k, (r10 - r01) * k)
    if r00 > r11 and r00 > r22:
        k = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        return ((r21 - r12) / k, 0.25 * k, (r01 + r10) / k, (r02 + r20) / k)
    if r11 > r22:
        k = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        return ((r02 - r20) / k, (r01 + r10) / k, 0.25 * k, (r12 + r21) / k)
    k = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
    return ((r10 - r01) / k, (r02 + r20) / k, (r12 + r21) / k, 0.25 * k)
