"""Rigid-body quadrotor dynamics, integrated with fixed-step RK4.

Frames: world z up (as in Blender); body frame FLU (x forward, y left, z up). Attitude is the unit
quaternion (w, x, y, z) rotating body vectors into the world, renormalised after every step.

State (17 floats): position (3), velocity (3), quaternion (4), body rates (3), rotor speeds (4).
Rotor i makes thrust k_f w_i^2 along body z and drag torque dir_i k_m w_i^2 about it; rotor
speeds follow their commands (clipped to the speed limits) with a first-order lag. Gravity, and
optionally linear drag against the air-relative velocity (which is how wind acts).

numpy's per-call overhead (microseconds) dwarfs the arithmetic of one 17-element state, so the
derivative and the RK4 step are plain Python float arithmetic: faster than the same
with small arrays, 7-12x measured by ``benchmarks/flight.py``.
"""

from __future__ import annotations

import math

import numpy as np

from ..vehicles import GRAVITY, Vehicle

STATE_SIZE = 17


def hover_state(vehicle: Vehicle, position, yaw: float = 0.0) -> list[float]:
    """At rest at ``position``, level, facing ``yaw``, rotors spinning at hover speed."""
    w = vehicle.hover_rotor_speed
    half = 0.5 * yaw
    return [float(v) for v in position] + [0.0, 0.0, 0.0,
                                          math.cos(half), 0.0, 0.0, math.sin(half),
                                          0.0, 0.0, 0.0, w, w, w, w]


class Quadrotor:
    """The dynamics of one vehicle; ``step`` advances a state list by ``dt`` seconds."""

    def __init__(self, vehicle: Vehicle, drag=None):
        self.vehicle = vehicle
        self.m = vehicle.mass
        self.ixx, self.iyy, self.izz = (float(v) for v in vehicle.inertia)
        self.kf, self.km = vehicle.k_f, vehicle.k_m
        self.tau = vehicle.motor_time_constant
        self.w_min, self.w_max = vehicle.rotor_speed_min, vehicle.rotor_speed_max
        self.rx = [float(v) for v in vehicle.rotor_positions[:, 0]]
        self.ry = [float(v) for v in vehicle.rotor_positions[:, 1]]
        self.dirs = [float(v) for v in vehicle.rotor_directions]
        drag = vehicle.drag if drag is None else np.asarray(drag, dtype=float)
        self.drag = [float(v) for v in np.broadcast_to(drag, (3,))]
        self.has_drag = any(self.drag)

    def clip_command(self, command) -> list[float]:
        lo, hi = self.w_min, self.w_max
        return [lo if c < lo else (hi if c > hi else float(c)) for c in command]

    def derivative(self, s: list[float], cmd: list[float], wind=(0.0, 0.0, 0.0)) -> list[float]:
        """ds/dt for state ``s`` under clipped rotor-speed commands ``cmd``."""
        (_, _, _, vx, vy, vz, qw, qx, qy, qz, p, q, r, w1, w2, w3, w4) = s
        kf = self.kf
        f1, f2, f3, f4 = kf * w1 * w1, kf * w2 * w2, kf * w3 * w3, kf * w4 * w4
        thrust = f1 + f2 + f3 + f4
        rx, ry, d = self.rx, self.ry, self.dirs
        tx = ry[0] * f1 + ry[1] * f2 + ry[2] * f3 + ry[3] * f4
        ty = -(rx[0] * f1 + rx[1] * f2 + rx[2] * f3 + rx[3] * f4)
        km = self.km
        tz = km * (d[0] * w1 * w1 + d[1] * w2 * w2 + d[2] * w3 * w3 + d[3] * w4 * w4)
        # Third column of the rotation matrix: body z in the world.
        r13 = 2.0 * (qx * qz + qw * qy)
        r23 = 2.0 * (qy * qz - qw * qx)
        r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
        inv_m = 1.0 / self.m
        ax, ay, az = thrust * r13 * inv_m, thrust * r23 * inv_m, thrust * r33 * inv_m - GRAVITY
        if self.has_drag:
            r11 = 1.0 - 2.0 * (qy * qy + qz * qz)
            r12 = 2.0 * (qx * qy - qw * qz)
            r21 = 2.0 * (qx * qy + qw * qz)
            r22 = 1.0 - 2.0 * (qx * qx + qz * qz)
            r31 = 2.0 * (qx * qz - qw * qy)
            r32 = 2.0 * (qy * qz + qw * qx)
            ux, uy, uz = vx - wind[0], vy - wind[1], vz - wind[2]
            # Air velocity in the body frame (R^T u), linear drag there, back to the world.
            bx = -self.drag[0] * (r11 * ux + r21 * uy + r31 * uz)
            by = -self.drag[1] * (r12 * ux + r22 * uy + r32 * uz)
            bz = -self.drag[2] * (r13 * ux + r23 * uy + r33 * uz)
            ax += (r11 * bx + r12 * by + r13 * bz) * inv_m
            ay += (r21 * bx + r22 * by + r23 * bz) * inv_m
            az += (r31 * bx + r32 * by + r33 * bz) * inv_m
        ixx, iyy, izz = self.ixx, self.iyy, self.izz
        inv_tau = 1.0 / self.tau
        return [
            vx, vy, vz, ax, ay, az,
            0.5 * (-qx * p - qy * q - qz * r),
            0.5 * (qw * p + qy * r - qz * q),
            0.5 * (qw * q - qx * r + qz * p),
            0.5 * (qw * r + qx * q - qy * p),
            (tx - (izz - iyy) * q * r) / ixx,
            (ty - (ixx - izz) * r * p) / iyy,
            (tz - (iyy - ixx) * p * q) / izz,
            (cmd[0] - w1) * inv_tau, (cmd[1] - w2) * inv_tau,
            (cmd[2] - w3) * inv_tau, (cmd[3] - w4) * inv_tau,
        ]

    def step(self, s: list[float], command, dt: float, wind=(0.0, 0.0, 0.0)) -> list[float]:
        """One RK4 step of ``dt`` with the rotor commands held; quaternion renormalised."""
        cmd = self.clip_command(command)
        f = self.derivative
        k1 = f(s, cmd, wind)
        h = 0.5 * dt
        k2 = f([a + h * b for a, b in zip(s, k1)], cmd, wind)
        k3 = f([a + h * b for a, b in zip(s, k2)], cmd, wind)
        k4 = f([a + dt * b for a, b in zip(s, k3)], cmd, wind)
        sixth = dt / 6.0
        out = [a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
               for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
        norm = math.sqrt(out[6] ** 2 + out[7] ** 2 + out[8] ** 2 + out[9] ** 2)
        out[6] /= norm
        out[7] /= norm
        out[8] /= norm
        out[9] /= norm
        return out
