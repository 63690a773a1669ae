"""The flight loop compiled with numba: reference, wind, cascaded PID, mixer and RK4 in one kernel.

The plain twin is ``simulate._fly`` with ``control/cascade.py``, ``control/mixer.py`` and
``dynamics.py``: this module repeats their arithmetic operation for operation and in the same
order (so that the flights agree to rounding, ``tests/core/test_kernel.py``), on float arrays
instead of lists and objects. It also evaluates the reference itself from a piecewise polynomial
(``trajectory/polynomial.py``'s layout), where the plain loop reads samples made before the flight.

Every function is in this one file on purpose: numba's cache is keyed on the source of the file
that defines the cached function, not on the files of the functions it calls, so a kernel split
over modules would load stale code after an edit of a callee. Only the entry points (``fly``, and
``open_loop`` for tests) are cached: a cached entry holds the machine code of all it calls. Constants
and memory are flat float arrays read at the offsets below (``compiled.py`` packs them): arrays
inside tuples would cost a reference count at every call, and minutes of compiling.

Measured by ``benchmarks/kernel.py`` on the project's 2-core machine (shared: load average 1.4-4.9
over seven runs), warm cache, the flight loop's wall time (report.json's ``simulation_wall_time_s``):

| map | steps | plain s | compiled s | speed-up |
| --- | --- | --- | --- | --- |
| window | 4,987 | 0.44-0.65 | 0.013-0.015 | 31-44x |
| forest | 8,493 | 0.66-0.99 | 0.017-0.033 | 28-39x |
| city | 73,805 | 4.8-11.6 | 0.16-0.34 | 30-44x |

(Python 3.11 with numpy 1.26 and 3.13 with numpy 2.5 alike; 220,000-490,000 steps a second, the
city's 148 s flown 430-920x faster than real time.) Compiling takes numba 13-25 s of one core
here, once: ``warm.py`` does it in the background after the first flight that finds it cold.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GRAVITY = 9.81
"""m/s^2, ``vehicles.GRAVITY`` (a constant here, folded by numba; a test holds them equal)."""

# Body: ``Quadrotor``'s constants (SI).
B_MASS, B_INERTIA, B_KF, B_KM, B_TAU, B_W_MIN, B_W_MAX = 0, 1, 4, 5, 6, 7, 8
B_RX, B_RY, B_DIRS, B_DRAG, B_HAS_DRAG = 9, 13, 17, 21, 24
BODY_SIZE = 25

# Law: ``CascadedPID``'s and its ``Mixer``'s constants (3 per axis x, y, z where plural).
L_POS_P, L_POS_I, L_POS_I_LIMIT, L_VEL_P, L_VEL_I, L_VEL_I_LIMIT, L_VEL_D = 0, 3, 4, 5, 8, 9, 10
L_ATT_P_XY, L_YAW_WEIGHT, L_RATE_P, L_RATE_I, L_RATE_I_LIMIT, L_RATE_D = 11, 12, 13, 16, 17, 18
L_OUTER_EVERY, L_OUTER_DT, L_INNER_DT, L_VEL_ALPHA, L_RATE_ALPHA = 19, 20, 21, 22, 23
L_MASS, L_INERTIA, L_TILT_TAN, L_ACCEL_MAX, L_RATE_MAX = 24, 25, 28, 29, 30
L_INVERSE, L_F_MIN, L_F_MAX, L_KF = 31, 47, 48, 49
"""``L_INVERSE``: the inverse allocation matrix, row-major (16): [T, tx, ty, tz] to thrusts."""
LAW_SIZE = 50

# Course: steps, air and the end of the flight.
C_DT, C_N_STEPS, C_DURATION, C_TOLERANCE, C_HOLD_S, C_GOAL = 0, 1, 2, 3, 4, 5
C_WINDY, C_WIND_MEAN, C_DECAY, C_KICK, C_SAMPLED = 8, 9, 12, 13, 14
COURSE_SIZE = 15

# Memory: what the controller and the loop carry from step to step.
M_POS_INT, M_VEL_INT, M_RATE_INT = 0, 3, 6
M_VEL_FILTER, M_RATE_FILTER = 9, 18
"""Low-pass filters, three per loop: last measurement (3), value (3), primed flag (3)."""
M_THRUST, M_Q_DES, M_RATE_FF = 27, 28, 32
M_ACCEL_SATURATED, M_MIXER_SATURATED = 35, 36
M_GUST = 37
"""The gusts' Ornstein-Uhlenbeck state (3), m/s."""
M_SETTLED_SINCE, M_HOLD_START = 40, 41
"""s; NaN while there is none."""
M_REF = 42
"""The reference of the current step (14): position, velocity, acceleration, jerk (3 each),
yaw, yaw rate."""
M_COMMAND, M_RP, M_YAW = 56, 60, 64
"""Scratch: rotor commands, roll/pitch/thrust and yaw parts of the rotor thrusts (4 each)."""
M_ACC, M_ALPHA = 68, 71
"""Scratch: the acceleration asked of the outer loops, m/s^2, and the angular acceleration
asked of the rate loop, rad/s^2 (3 each)."""
MEMORY_SIZE = 74

SATURATIONS = ("accel", "tilt", "rate", "mixer_yaw", "mixer_thrust", "pos_integrator",
               "vel_integrator", "rate_integrator")
S_ACCEL, S_TILT, S_RATE, S_MIXER_YAW, S_MIXER_THRUST, S_POS_INT, S_VEL_INT, S_RATE_INT = range(8)

RUNNING, HELD, NOT_FINITE = 0, 1, 2
"""How a call of ``fly`` ended: steps left, settled at the goal, a reference not finite."""


def memory(thrust: float) -> np.ndarray:
    """The memory of a flight before its first step (hovering thrust ``thrust``, N)."""
    m = np.zeros(MEMORY_SIZE)
    m[M_THRUST] = thrust
    m[M_Q_DES] = 1.0
    m[M_SETTLED_SINCE] = m[M_HOLD_START] = math.nan
    return m


# ---------------------------------------------------------------------------- small helpers

@njit
def _max(a, b):
    """Python's ``max(a, b)`` (the first unless the second is larger)."""
    return b if b > a else a


@njit
def _min(a, b):
    """Python's ``min(a, b)``."""
    return b if b < a else a


@njit
def _clamp(value, limit):
    return limit if value > limit else (-limit if value < -limit else value)


@njit
def _qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@njit
def _segment(knots, t):
    """numpy's ``searchsorted(knots, t, side='right') - 1``, clipped to a segment index."""
    lo, hi = 0, len(knots)
    while lo < hi:
        mid = (lo + hi) // 2
        if knots[mid] <= t:
            lo = mid + 1
        else:
            hi = mid
    seg = lo - 1
    return 0 if seg < 0 else (len(knots) - 2 if seg > len(knots) - 2 else seg)


# ---------------------------------------------------------------------------- the reference

@njit
def _polynomial(poly, knots, t, out, at):
    """Position, velocity, acceleration and jerk at ``t`` into ``out[at:at + 12]``
    (``Trajectory.evaluate``: clamped to the ends, derivatives zero outside)."""
    duration = knots[-1]
    clamped = min(max(t, 0.0), duration)
    seg = _segment(knots, clamped)
    tau = clamped - knots[seg]
    outside = t < 0.0 or t > duration
    for order in range(4):
        for axis in range(3):
            value = 0.0
            if order == 0 or not outside:
                value = poly[order, seg, axis, 7]
                for k in range(6, -1, -1):
                    value = value * tau + poly[order, seg, axis, k]
            out[at + 3 * order + axis] = value


@njit
def _yaw(knots, values, t, out, at):
    """Yaw and yaw rate at ``t`` into ``out[at:at + 2]`` (``YawProfile.evaluate``: a smootherstep
    between the knots' headings)."""
    t = min(max(t, knots[0]), knots[-1])
    seg = _segment(knots, t)
    span = knots[seg + 1] - knots[seg]
    u = (t - knots[seg]) / span if span > 0 else 1.0
    s = u**3 * (10 - 15 * u + 6 * u**2)
    ds = 30 * u**2 * (1 - u) ** 2
    delta = values[seg + 1] - values[seg]
    out[at] = values[seg] + delta * s
    out[at + 1] = delta * ds / span if span > 0 else 0.0


@njit
def _reference(course, poly, knots, yaw_knots, yaw_values, sampled, row, m):
    """The reference of step ``row`` into ``m[M_REF:M_REF + 14]``; False if it is not finite."""
    at = M_REF
    if course[C_SAMPLED] != 0.0:
        for i in range(14):
            m[at + i] = sampled[row, i]
        return True
    t = row * course[C_DT]
    _polynomial(poly, knots, t, m, at)
    _yaw(yaw_knots, yaw_values, t, m, at + 12)
    for i in range(14):
        if not math.isfinite(m[at + i]):
            return False
    return True


# ---------------------------------------------------------------------------- outer loops

@njit
def _low_pass(m, k, measurement, alpha, dt):
    """``LowPass.derivative`` of the filter whose last measurement is ``m[k]``."""
    if m[k + 6] != 0.0:
        raw = (measurement - m[k]) / dt
        m[k + 3] += alpha * (raw - m[k + 3])
    m[k + 6] = 1.0
    m[k] = measurement
    return m[k + 3]


@njit
def _integrate(m, k, gain, error, dt, limit):
    """An integrator of ``CascadedPID``: advanced, then clamped to ``limit`` (True if it was)."""
    m[k] += gain * error * dt
    if abs(m[k]) > limit:
        m[k] = _clamp(m[k], limit)
        return True
    return False


@njit
def _axis(law, i, s, m, counts):
    """Position and velocity PID of one axis: the acceleration it asks for, m/s^2."""
    e_p = m[M_REF + i] - s[i]
    if law[L_POS_I] != 0.0 and m[M_ACCEL_SATURATED] == 0.0 and _integrate(
            m, M_POS_INT + i, law[L_POS_I], e_p, law[L_OUTER_DT], law[L_POS_I_LIMIT]):
        counts[S_POS_INT] += 1
    v_ref = m[M_REF + 3 + i] + law[L_POS_P + i] * e_p + m[M_POS_INT + i]
    e_v = v_ref - s[3 + i]
    if law[L_VEL_I] != 0.0 and m[M_ACCEL_SATURATED] == 0.0 and _integrate(
            m, M_VEL_INT + i, law[L_VEL_I], e_v, law[L_OUTER_DT], law[L_VEL_I_LIMIT]):
        counts[S_VEL_INT] += 1
    d_meas = _low_pass(m, M_VEL_FILTER + i, s[3 + i], law[L_VEL_ALPHA], law[L_OUTER_DT])
    return m[M_REF + 6 + i] + law[L_VEL_P + i] * e_v + m[M_VEL_INT + i] - law[L_VEL_D] * d_meas


@njit
def _limit_acceleration(law, ax, ay, az, m, counts):
    """``CascadedPID._limit_acceleration``: no less than 0.8 g down, the tilt cap, the norm cap."""
    m[M_ACCEL_SATURATED] = 0.0
    az = _max(az, -0.8 * GRAVITY)
    horizontal = math.hypot(ax, ay)
    limit = law[L_TILT_TAN] * (az + GRAVITY)
    if horizontal > limit:
        scale = limit / horizontal
        ax *= scale
        ay *= scale
        counts[S_TILT] += 1
        m[M_ACCEL_SATURATED] = 1.0
    norm = math.sqrt(ax**2 + ay**2 + az**2)
    cap = law[L_ACCEL_MAX]
    if norm > cap:
        ax, ay, az = ax * cap / norm, ay * cap / norm, az * cap / norm
        counts[S_ACCEL] += 1
        m[M_ACCEL_SATURATED] = 1.0
    return ax, ay, az


@njit
def _quat_from_axes(r00, r10, r20, r01, r11, r21, r02, r12, r22):
    """``cascade._quat_from_axes`` (Shepperd), the columns given one after the other."""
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


@njit
def _attitude_target(law, s, ax, ay, az, m):
    """``CascadedPID._attitude_target``: thrust, desired attitude, body-rate feed-forward."""
    mass = law[L_MASS]
    fx, fy, fz = mass * ax, mass * ay, mass * (az + GRAVITY)
    f_norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    zx, zy, zz = fx / f_norm, fy / f_norm, fz / f_norm
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    b0, b1, b2 = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)
    m[M_THRUST] = _max(0.0, fx * b0 + fy * b1 + fz * b2)
    cx, cy = math.cos(m[M_REF + 12]), math.sin(m[M_REF + 12])
    yx, yy, yz = zy * 0.0 - zz * cy, zz * cx - zx * 0.0, zx * cy - zy * cx
    y_norm = math.sqrt(yx * yx + yy * yy + yz * yz)
    yx, yy, yz = yx / y_norm, yy / y_norm, yz / y_norm
    xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
    m[M_Q_DES], m[M_Q_DES + 1], m[M_Q_DES + 2], m[M_Q_DES + 3] = _quat_from_axes(
        xx, xy, xz, yx, yy, yz, zx, zy, zz)
    j0, j1, j2 = m[M_REF + 9], m[M_REF + 10], m[M_REF + 11]
    zj = zx * j0 + zy * j1 + zz * j2
    k = mass / f_norm
    hx, hy, hz = k * (j0 - zj * zx), k * (j1 - zj * zy), k * (j2 - zj * zz)
    m[M_RATE_FF] = -(hx * yx + hy * yy + hz * yz)
    m[M_RATE_FF + 1] = hx * xx + hy * xy + hz * xz
    m[M_RATE_FF + 2] = m[M_REF + 13] * zz


# ---------------------------------------------------------------------------- inner loops

@njit
def _prioritised_error(qw, qx, qy, qz, dw, dx, dy, dz, yaw_weight):
    """``cascade._prioritised_error``: tilt corrected fully, yaw by ``yaw_weight`` of the way."""
    e0, e1, e2 = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)
    d0, d1, d2 = 2 * (dx * dz + dw * dy), 2 * (dy * dz - dw * dx), 1 - 2 * (dx * dx + dy * dy)
    dot = e0 * d0 + e1 * d1 + e2 * d2
    if dot > -0.99999:
        r0, r1, r2, r3 = 1.0 + dot, e1 * d2 - e2 * d1, e2 * d0 - e0 * d2, e0 * d1 - e1 * d0
        n = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
        rw, rx, ry, rz = _qmul(r0 / n, r1 / n, r2 / n, r3 / n, qw, qx, qy, qz)
    else:
        rw, rx, ry, rz = dw, dx, dy, dz
    mix = _qmul(rw, -rx, -ry, -rz, dw, dx, dy, dz)
    mw = _max(-1.0, _min(1.0, mix[0]))
    mz = _max(-1.0, _min(1.0, mix[3]))
    if mw < 0.0:
        mw, mz = -mw, -mz
    w = _min(_max(yaw_weight, 0.0), 1.0)
    tw, tx, ty, tz = _qmul(rw, rx, ry, rz, math.cos(w * math.acos(mw)), 0.0, 0.0,
                           math.sin(w * math.asin(mz)))
    err = _qmul(qw, -qx, -qy, -qz, tw, tx, ty, tz)
    if err[0] < 0.0:
        return (-err[0], -err[1], -err[2], -err[3])
    return err


@njit
def _rate_axis(law, i, rate_des, s, m, counts):
    """The body-rate PID of one axis: the angular acceleration it asks for, rad/s^2."""
    if abs(rate_des) > law[L_RATE_MAX]:
        rate_des = _clamp(rate_des, law[L_RATE_MAX])
        counts[S_RATE] += 1
    e = rate_des - s[10 + i]
    if law[L_RATE_I] != 0.0 and m[M_MIXER_SATURATED] == 0.0 and _integrate(
            m, M_RATE_INT + i, law[L_RATE_I], e, law[L_INNER_DT], law[L_RATE_I_LIMIT]):
        counts[S_RATE_INT] += 1
    d_meas = _low_pass(m, M_RATE_FILTER + i, s[10 + i], law[L_RATE_ALPHA], law[L_INNER_DT])
    return law[L_RATE_P + i] * e + m[M_RATE_INT + i] - law[L_RATE_D] * d_meas


@njit
def _control(law, step, s, m, counts):
    """``CascadedPID.update``: rotor-speed commands (rad/s) into ``m[M_COMMAND:]``."""
    if step % int(law[L_OUTER_EVERY]) == 0:  # the outer loops, at their own rate
        for i in range(3):
            m[M_ACC + i] = _axis(law, i, s, m, counts)
        ax, ay, az = _limit_acceleration(law, m[M_ACC], m[M_ACC + 1], m[M_ACC + 2], m, counts)
        _attitude_target(law, s, ax, ay, az, m)
    ew, ex, ey, ez = _prioritised_error(s[6], s[7], s[8], s[9], m[M_Q_DES], m[M_Q_DES + 1],
                                        m[M_Q_DES + 2], m[M_Q_DES + 3], law[L_YAW_WEIGHT])
    k = 2.0 * law[L_ATT_P_XY]
    m[M_ALPHA], m[M_ALPHA + 1], m[M_ALPHA + 2] = k * ex, k * ey, k * ez
    for i in range(3):
        m[M_ALPHA + i] = _rate_axis(law, i, m[M_ALPHA + i] + m[M_RATE_FF + i], s, m, counts)
    a0, a1, a2 = m[M_ALPHA], m[M_ALPHA + 1], m[M_ALPHA + 2]
    p, q, r = s[10], s[11], s[12]
    ixx, iyy, izz = law[L_INERTIA], law[L_INERTIA + 1], law[L_INERTIA + 2]
    _mix(law, m[M_THRUST], ixx * a0 + (izz - iyy) * q * r, iyy * a1 + (ixx - izz) * r * p,
         izz * a2 + (iyy - ixx) * p * q, m, counts)


# ---------------------------------------------------------------------------- the mixer

@njit
def _fits(law, m, share):
    """Whether roll/pitch/thrust plus ``share`` of the yaw part fit every rotor's range."""
    for i in range(4):
        v = m[M_RP + i] + share * m[M_YAW + i]
        if not (law[L_F_MIN] - 1e-12 <= v <= law[L_F_MAX] + 1e-12):
            return False
    return True


@njit
def _yaw_share(law, m):
    """The largest share of the yaw torque that still fits (each rotor a linear bound)."""
    share = 1.0
    for i in range(4):
        rp, yaw = m[M_RP + i], m[M_YAW + i]
        if yaw > 0:
            share = _min(share, (law[L_F_MAX] - rp) / yaw)
        elif yaw < 0:
            share = _min(share, (law[L_F_MIN] - rp) / yaw)
    return _max(share, 0.0)


@njit
def _without_yaw(law, m):
    """Yaw dropped, the collective shifted (or the roll/pitch spread scaled) so the rest fits."""
    rp0, rp1, rp2, rp3 = m[M_RP], m[M_RP + 1], m[M_RP + 2], m[M_RP + 3]
    low, high = min(rp0, rp1, rp2, rp3), max(rp0, rp1, rp2, rp3)
    f_min, f_max = law[L_F_MIN], law[L_F_MAX]
    spread, room = high - low, f_max - f_min
    if spread <= room:
        shift = (f_min - low) if low < f_min else (f_max - high)
        for i in range(4):
            m[M_COMMAND + i] = m[M_RP + i] + shift
        return
    middle = 0.5 * (f_min + f_max)
    mean = (rp0 + rp1 + rp2 + rp3) / 4.0
    scale = room / spread
    for i in range(4):
        m[M_COMMAND + i] = middle + (m[M_RP + i] - mean) * scale


@njit
def _mix(law, thrust, tx, ty, tz, m, counts):
    """``Mixer.rotor_speeds``: rotor speeds (rad/s) into ``m[M_COMMAND:]``, yaw given up first."""
    for i in range(4):
        row = L_INVERSE + 4 * i
        m[M_RP + i] = law[row] * thrust + law[row + 1] * tx + law[row + 2] * ty
        m[M_YAW + i] = law[row + 3] * tz
    share = 1.0
    if _fits(law, m, 1.0):
        m[M_MIXER_SATURATED] = 0.0
    elif _fits(law, m, 0.0):
        m[M_MIXER_SATURATED] = 1.0
        counts[S_MIXER_YAW] += 1
        share = _yaw_share(law, m)
    else:
        m[M_MIXER_SATURATED] = 1.0
        counts[S_MIXER_YAW] += 1
        counts[S_MIXER_THRUST] += 1
        share = -1.0
        _without_yaw(law, m)
    for i in range(4):
        f = m[M_COMMAND + i] if share < 0.0 else m[M_RP + i] + share * m[M_YAW + i]
        m[M_COMMAND + i] = math.sqrt(_min(_max(f, law[L_F_MIN]), law[L_F_MAX]) / law[L_KF])


# ---------------------------------------------------------------------------- the dynamics

@njit
def _drag(body, s, wx, wy, wz, out, at):
    """Linear drag against the air-relative velocity, in the body frame, added to
    ``out[at + 3:at + 6]`` (``Quadrotor.derivative``'s drag)."""
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    r11, r12, r13 = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy)
    r21, r22, r23 = 2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx)
    r31, r32, r33 = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
    ux, uy, uz = s[3] - wx, s[4] - wy, s[5] - wz
    bx = -body[B_DRAG] * (r11 * ux + r21 * uy + r31 * uz)
    by = -body[B_DRAG + 1] * (r12 * ux + r22 * uy + r32 * uz)
    bz = -body[B_DRAG + 2] * (r13 * ux + r23 * uy + r33 * uz)
    inv_m = 1.0 / body[B_MASS]
    out[at + 3] += (r11 * bx + r12 * by + r13 * bz) * inv_m
    out[at + 4] += (r21 * bx + r22 * by + r23 * bz) * inv_m
    out[at + 5] += (r31 * bx + r32 * by + r33 * bz) * inv_m


@njit
def _derivative(body, s, m, wx, wy, wz, out, at):
    """``Quadrotor.derivative``: ds/dt of state ``s`` under the clipped commands
    ``m[M_COMMAND:]`` into ``out[at:at + 17]``."""
    qw, qx, qy, qz, p, q, r = s[6], s[7], s[8], s[9], s[10], s[11], s[12]
    w1, w2, w3, w4 = s[13], s[14], s[15], s[16]
    kf = body[B_KF]
    f1, f2, f3, f4 = kf * w1 * w1, kf * w2 * w2, kf * w3 * w3, kf * w4 * w4
    thrust = f1 + f2 + f3 + f4
    tx = body[B_RY] * f1 + body[B_RY + 1] * f2 + body[B_RY + 2] * f3 + body[B_RY + 3] * f4
    ty = -(body[B_RX] * f1 + body[B_RX + 1] * f2 + body[B_RX + 2] * f3 + body[B_RX + 3] * f4)
    tz = body[B_KM] * (body[B_DIRS] * w1 * w1 + body[B_DIRS + 1] * w2 * w2
                       + body[B_DIRS + 2] * w3 * w3 + body[B_DIRS + 3] * w4 * w4)
    inv_m = 1.0 / body[B_MASS]
    out[at], out[at + 1], out[at + 2] = s[3], s[4], s[5]
    out[at + 3] = thrust * (2.0 * (qx * qz + qw * qy)) * inv_m
    out[at + 4] = thrust * (2.0 * (qy * qz - qw * qx)) * inv_m
    out[at + 5] = thrust * (1.0 - 2.0 * (qx * qx + qy * qy)) * inv_m - GRAVITY
    if body[B_HAS_DRAG] != 0.0:
        _drag(body, s, wx, wy, wz, out, at)
    out[at + 6] = 0.5 * (-qx * p - qy * q - qz * r)
    out[at + 7] = 0.5 * (qw * p + qy * r - qz * q)
    out[at + 8] = 0.5 * (qw * q - qx * r + qz * p)
    out[at + 9] = 0.5 * (qw * r + qx * q - qy * p)
    ixx, iyy, izz = body[B_INERTIA], body[B_INERTIA + 1], body[B_INERTIA + 2]
    out[at + 10] = (tx - (izz - iyy) * q * r) / ixx
    out[at + 11] = (ty - (ixx - izz) * r * p) / iyy
    out[at + 12] = (tz - (iyy - ixx) * p * q) / izz
    inv_tau = 1.0 / body[B_TAU]
    for i in range(4):
        out[at + 13 + i] = (m[M_COMMAND + i] - s[13 + i]) * inv_tau


@njit
def _rk4(body, s, m, dt, wx, wy, wz, k, tmp):
    """``Quadrotor.step``: one RK4 step of ``dt`` of ``s`` in place, the commands
    ``m[M_COMMAND:]`` clipped (there) and held; ``k`` (68) and ``tmp`` (17) are scratch."""
    lo, hi = body[B_W_MIN], body[B_W_MAX]
    for i in range(4):
        c = m[M_COMMAND + i]
        m[M_COMMAND + i] = lo if c < lo else (hi if c > hi else c)
    h = 0.5 * dt
    for stage in range(4):  # k1 at s, k2 at s + h k1, k3 at s + h k2, k4 at s + dt k3
        weight = h if stage < 3 else dt
        for i in range(17):
            tmp[i] = s[i] if stage == 0 else s[i] + weight * k[17 * (stage - 1) + i]
        _derivative(body, tmp, m, wx, wy, wz, k, 17 * stage)
    sixth = dt / 6.0
    for i in range(17):
        s[i] = s[i] + sixth * (k[i] + 2.0 * k[17 + i] + 2.0 * k[34 + i] + k[51 + i])
    norm = math.sqrt(s[6] ** 2 + s[7] ** 2 + s[8] ** 2 + s[9] ** 2)
    for i in range(6, 10):
        s[i] /= norm


# ---------------------------------------------------------------------------- the loop

@njit
def _held(course, s, m, row):
    """``simulate._settled_since`` at step ``row``: True once the drone has held for long enough."""
    t = row * course[C_DT]
    if t < course[C_DURATION]:
        return False
    g = C_GOAL
    error = math.sqrt((s[0] - course[g]) ** 2 + (s[1] - course[g + 1]) ** 2
                      + (s[2] - course[g + 2]) ** 2)
    speed = math.sqrt(s[3] ** 2 + s[4] ** 2 + s[5] ** 2)
    if error < course[C_TOLERANCE] and speed < 0.1:
        if math.isnan(m[M_SETTLED_SINCE]):
            m[M_SETTLED_SINCE] = t
    else:
        m[M_SETTLED_SINCE] = math.nan
    if not math.isnan(m[M_SETTLED_SINCE]) and t - m[M_SETTLED_SINCE] >= course[C_HOLD_S]:
        m[M_HOLD_START] = m[M_SETTLED_SINCE]
        return True
    return False


@njit
def _wind(course, m, normals, step, wind):
    """The wind of step ``step`` into ``wind[step]``, then the gusts advanced (``Wind.series``)."""
    if course[C_WINDY] == 0.0:
        return
    for a in range(3):
        wind[step, a] = m[M_GUST + a] + course[C_WIND_MEAN + a]
        m[M_GUST + a] = course[C_DECAY] * m[M_GUST + a] + course[C_KICK] * normals[step, a]


@njit
def _record(m, row, desired):
    """The reference of step ``row`` into ``desired[row]`` (14)."""
    for i in range(14):
        desired[row, i] = m[M_REF + i]


@njit(cache=True)
def fly(body, law, course, poly, knots, yaw_knots, yaw_values, sampled, normals, m, counts,
        states, desired, wind, start, stop) -> tuple[int, int]:
    """Steps ``start`` to ``stop`` (at most) of the flight, states into ``states`` (step 0's is
    the caller's), the reference into ``desired`` and the wind into ``wind``; the step reached
    and ``RUNNING``, ``HELD`` or ``NOT_FINITE``."""
    s, k, tmp = np.empty(17), np.empty(68), np.empty(17)
    for i in range(17):
        s[i] = states[start, i]
    n_steps = int(course[C_N_STEPS])
    if start == 0:
        if not _reference(course, poly, knots, yaw_knots, yaw_values, sampled, start, m):
            return start, NOT_FINITE
        _record(m, start, desired)
    end = min(stop, n_steps - 1)
    for step in range(start, end):
        _control(law, step, s, m, counts)
        _wind(course, m, normals, step, wind)
        _rk4(body, s, m, course[C_DT], wind[step, 0], wind[step, 1], wind[step, 2], k, tmp)
        row = step + 1
        for i in range(17):
            states[row, i] = s[i]
        if not _reference(course, poly, knots, yaw_knots, yaw_values, sampled, row, m):
            return row, NOT_FINITE
        _record(m, row, desired)
        if _held(course, s, m, row):
            if course[C_WINDY] != 0.0:  # the wind row of the last state
                for a in range(3):
                    wind[row, a] = m[M_GUST + a] + course[C_WIND_MEAN + a]
            return row, HELD
    if end == n_steps - 1 and course[C_WINDY] != 0.0:
        for a in range(3):
            wind[end, a] = m[M_GUST + a] + course[C_WIND_MEAN + a]
    return max(end, start), RUNNING


@njit(cache=True)
def open_loop(body, state, commands, dt, substeps) -> np.ndarray:
    """The dynamics alone: the states after each row of rotor commands ``commands`` (n, 4),
    rad/s, held for ``substeps`` RK4 steps of ``dt``, (n + 1, 17) from ``state``. For the tests
    against ``Quadrotor.step`` and RotorPy; flights never compile it."""
    n = commands.shape[0]
    out, s, m = np.empty((n + 1, 17)), np.empty(17), np.zeros(MEMORY_SIZE)
    k, tmp = np.empty(68), np.empty(17)
    for i in range(17):
        s[i] = out[0, i] = state[i]
    for row in range(n):
        for _ in range(substeps):
            for j in range(4):
                m[M_COMMAND + j] = commands[row, j]
            _rk4(body, s, m, dt, 0.0, 0.0, 0.0, k, tmp)
        for i in range(17):
            out[row + 1, i] = s[i]
    return out
