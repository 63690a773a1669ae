"""Segment times: optimise J(T) = snap(T) + k_T sum(T), then scale to the drone's limits.

Time allocation minimises the original work's objective subject to T_i >= L_i / v_max (its
minimum time from the velocity limit). Two methods:

- ``lbfgs`` (the default): L-BFGS-B with the exact analytic gradient of the closed form (by the
  envelope theorem, dJ/dT_i needs only segment i's own cost matrix), in log T so that steps stay
  positive and well scaled. Chosen as the default because it reaches the same optimum as COBYLA
  in a fraction of the evaluations (see ``benchmarks/trajectory.py``).
- ``cobyla``: the original work's derivative-free COBYLA with the bounds as constraints.

Then ``balance_times`` evens out the segments' use of the limits (optional, on by default in
``build``), before the final uniform scaling.

Note that snap(T) is homogeneous of degree -7 in T, so k_T only sets the overall pace: the ratios
between segment times are what the optimisation decides. The overall pace is then set by
``scale_to_limits``: one uniform factor on all times, found by bisection on a dense sampling,
makes the tightest of speed, acceleration, thrust and tilt limits hold with equality.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..base.errors import OptionsError, TrajectoryError
from ..base.settings import check_all, setting
from ..base.threads import one_blas_thread
from ..vehicles import GRAVITY, Vehicle, load_vehicle
from .minsnap import coefficients, snap_cost, snap_cost_and_gradient, solve_end_states
from .polynomial import derivative_coeffs, horner

TIME_METHODS = ("lbfgs", "cobyla")

MAX_TIME_STRETCH = 1e3
"""No segment may take more than this many times its minimum (v_max) time."""

SAMPLING_ALLOWANCE = 2e-4
"""Relative slack on the scale factor for peaks between samples (256 per segment)."""

MIN_ITERATIONS = 200
"""Least iteration cap of the L-BFGS-B time allocation (see ``allocate_times``)."""

MAX_SPEED_MPS = 30.0
"""Largest ``--v-max``, m/s: racing quadrotors peak around 30 m/s (108 km/h); the simulated
Tello-class drone and Crazyflie fly far below (2 m/s by default; the Tello SDK's commands stop
at 1 m/s), so anything above is a typo."""

MAX_ACCEL_MPS2 = 50.0
"""Largest ``--a-max``, m/s^2: about 5 g, what racing quadrotors peak at; the simulated drones'
thrust (``Limits.thrust_accel_max``, 13 m/s^2) allows far less."""


@dataclass(frozen=True)
class Limits:
    """What the trajectory may ask of the drone: the user's speed and acceleration limits, and
    the drone's tilt and thrust (``vehicles.toml``'s ``limits``: the default drone's unless
    ``for_vehicle`` says which)."""

    v_max: float = setting(2.0, "--v-max", "speed limit", unit="m/s", minimum=0.0,
                           exclusive_minimum=True, maximum=MAX_SPEED_MPS, metavar="V")
    """Speed, m/s."""
    a_max: float = setting(4.0, "--a-max", "acceleration limit", unit="m/s^2", minimum=0.0,
                           exclusive_minimum=True, maximum=MAX_ACCEL_MPS2, metavar="A")
    """Acceleration magnitude, m/s^2."""
    tilt_max_deg: float = field(
        default_factory=lambda: load_vehicle().limits.trajectory_tilt_max_deg)
    """Angle between the thrust direction (a + g) and world z, degrees."""
    thrust_accel_max: float = field(
        default_factory=lambda: load_vehicle().limits.trajectory_thrust_accel_max)
    """|a + g| in m/s^2, i.e. thrust per unit mass."""

    def __post_init__(self) -> None:
        check_all(self)
        for name in ("tilt_max_deg", "thrust_accel_max"):
            if not getattr(self, name) > 0:
                raise OptionsError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.thrust_accel_max <= GRAVITY:
            raise OptionsError(f"thrust_accel_max {self.thrust_accel_max} m/s^2 cannot hold a hover")

    def for_vehicle(self, vehicle: Vehicle) -> Limits:
        """These speed and acceleration limits, with ``vehicle``'s tilt and thrust."""
        return replace(self, tilt_max_deg=vehicle.limits.trajectory_tilt_max_deg,
                       thrust_accel_max=vehicle.limits.trajectory_thrust_accel_max)


WARM_MIN_ITERATIONS = 50
"""Fewest iterations of a re-fit that keeps most durations (at most one per free segment
beyond this): the city's chain never meets the tolerances within its cap, so the cap is what
a re-fit costs; after a repair on the city, 102 free segments flew 122.41 s with the whole
cap (261 evaluations) and 122.42 s with this one (174), against 121.94 s for a full fit."""

FREED_NEIGHBOURS = 2
"""Known segment durations within this many segments of a changed one are optimised again with
it (``allocate_times``' ``initial``): the junction's neighbours adapt to the new segments."""


def minimum_times(waypoints: np.ndarray, v_max: float, floor: float = 1e-3) -> np.ndarray:
    """The original work's bound: each leg at most at v_max (and never below ``floor`` s)."""
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    return np.maximum(lengths / v_max, floor)


def allocate_times(
    waypoints: np.ndarray,
    limits: Limits,
    k_time: float = 1.0,
    method: str = "lbfgs",
    max_iterations: int | None = None,
    initial: np.ndarray | None = None,
) -> tuple[np.ndarray, dict]:
    """Segment durations minimising snap + k_time * total time, with T_i >= L_i / v_max; at
    most ``max_iterations`` (default: ``MIN_ITERATIONS`` or one per segment if more, as long
    chains need: a 20 km leg in 447 pieces flew 3 % slow after 200). ``initial``: known
    durations per segment (NaN: none), e.g. those a re-plan keeps from the trajectory before an
    edit: they are kept, except within ``FREED_NEIGHBOURS`` segments of an unknown one, and
    only the others are optimised (a local repair's re-fit on the window map: 73 evaluations
    against 223; a city chain runs to its iteration cap either way). COBYLA (the original
    work's method) only starts from them and optimises every duration, with its full cap."""
    if method not in TIME_METHODS:
        raise OptionsError(f"unknown time method {method!r} (expected {', '.join(TIME_METHODS)})")
    t_min = minimum_times(waypoints, limits.v_max)
    if max_iterations is None:
        max_iterations = max(MIN_ITERATIONS, len(t_min))
    t0, fixed = _first_guess(t_min, initial)
    evaluations = 0

    def objective(times: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        return snap_cost(solve_end_states(waypoints, times), times) + k_time * times.sum()

    if method == "lbfgs":
        scale = objective(t0)  # keep J near 1 for the optimiser's tolerances

        def in_logs(log_t: np.ndarray) -> tuple[float, np.ndarray]:
            nonlocal evaluations
            evaluations += 1
            times = np.exp(log_t)
            try:
                states = solve_end_states(waypoints, times)
            except np.linalg.LinAlgError:  # a degenerate trial point: steer back to the start
                return 1e12, 1e12 * (log_t - np.log(t0))
            cost, gradient = snap_cost_and_gradient(states, times)
            value = cost + k_time * times.sum()
            grad = (gradient + k_time) * times
            return value / scale, grad / scale

        if fixed.any():  # started at the known optimum: the free segments' share of the cap
            max_iterations = min(max_iterations, max(WARM_MIN_ITERATIONS, int((~fixed).sum())))
        times = _lbfgs(in_logs, t0, t_min, ~fixed, max_iterations)
    else:
        times = _cobyla(objective, t0, t_min, max_iterations * 10)
    return times, {"time_method": method, "k_time": k_time, "evaluations": evaluations,
                   "objective": float(objective(times))}


def _first_guess(t_min: np.ndarray, initial: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The optimiser's start (a trapezoid-like guess, legs flown at about half the speed limit,
    or the known durations) and which durations stay fixed (``allocate_times``)."""
    t0 = 2.0 * t_min
    fixed = np.zeros(len(t_min), dtype=bool)
    if initial is not None:
        guess = np.asarray(initial, dtype=float)
        known = np.isfinite(guess)
        t0[known] = np.clip(guess[known], t_min[known], t_min[known] * MAX_TIME_STRETCH)
        fixed = known & ~_near(~known, FREED_NEIGHBOURS)
    return t0, fixed


def _lbfgs(in_logs: Callable, t0: np.ndarray, t_min: np.ndarray, free: np.ndarray,
           max_iterations: int) -> np.ndarray:
    """L-BFGS-B over the log-durations marked ``free`` (the others stay at ``t0``); upper bounds
    keep the line search from exp-overflowing into degenerate times. The fixed durations come
    back as given, bit for bit (not through exp(log(t)))."""
    from scipy.optimize import minimize  # on first use: the CLI's parser needs no scipy

    log_t = np.log(t0)
    times = t0.copy()
    if free.any():
        def free_part(log_free: np.ndarray) -> tuple[float, np.ndarray]:
            trial = log_t.copy()
            trial[free] = log_free
            value, grad = in_logs(trial)
            return value, grad[free]

        with one_blas_thread():
            result = minimize(
                free_part, log_t[free], jac=True, method="L-BFGS-B",
                bounds=[(np.log(lo), np.log(lo * MAX_TIME_STRETCH)) for lo in t_min[free]],
                options={"maxiter": max_iterations, "ftol": 1e-10, "gtol": 1e-7})
        times[free] = np.maximum(np.exp(result.x), t_min[free])
    return times


def _near(mask: np.ndarray, reach: int) -> np.ndarray:
    """Where ``mask`` holds within ``reach`` places either side."""
    near = mask.copy()
    for shift in range(1, reach + 1):
        near[shift:] |= mask[:-shift]
        near[:-shift] |= mask[shift:]
    return near


def _cobyla(objective: Callable[[np.ndarray], float], t0: np.ndarray, t_min: np.ndarray,
            max_iterations: int) -> np.ndarray:
    """The original work's COBYLA, with T_i >= t_min_i as constraints."""
    from scipy.optimize import minimize

    constraints = [{"type": "ineq", "fun": lambda t, i=i: t[i] - t_min[i]}
                   for i in range(len(t_min))]

    def guarded(times: np.ndarray) -> float:
        # COBYLA may step outside its constraints on the way: evaluate at the nearest
        # admissible times (the closed form needs T > 0) plus a penalty for the excursion.
        clipped = np.maximum(times, t_min)
        return objective(clipped) + 1e3 * float(np.sum(clipped - times))

    with one_blas_thread():
        result = minimize(guarded, t0, method="COBYLA", constraints=constraints,
                          options={"maxiter": max_iterations, "rhobeg": 0.5 * float(t_min.min())})
    return np.maximum(result.x, t_min)


def balance_times(waypoints: np.ndarray, durations: np.ndarray, limits: Limits,
                  iterations: int = 25, samples_per_segment: int = 24) -> np.ndarray:
    """Even out how hard each segment works: shrink the segments whose peak demand (speed, or
    the square root of acceleration, over its limit) is below the busiest one's, by the square
    root of that ratio, and repeat; keep the times that give the shortest trajectory once scaled
    to the limits (sum(T) times the largest demand ratio, since both measures scale as 1/T).
    Uniform scaling alone lets the one segment that accelerates from rest set the pace of all;
    balanced, the trajectory cruises near v_max wherever the path allows."""
    times = np.asarray(durations, dtype=float).copy()
    n = samples_per_segment
    best, best_duration = times.copy(), np.inf
    for _ in range(iterations):
        vel, acc = peak_demands(waypoints, times, n)
        speed = np.linalg.norm(vel, axis=1).reshape(len(times), n).max(axis=1) / limits.v_max
        accel = np.sqrt(np.linalg.norm(acc, axis=1).reshape(len(times), n).max(axis=1) / limits.a_max)
        ratio = np.maximum(np.maximum(speed, accel), 1e-9)
        scaled = times.sum() * ratio.max()
        if scaled < best_duration * (1.0 - 1e-4):
            best, best_duration = times.copy(), scaled
        elif scaled > best_duration:
            break  # got worse: the previous times were the best this can do
        times = times * np.sqrt(np.clip(ratio / ratio.max(), 0.25, 1.0))
    return best


def peak_demands(waypoints: np.ndarray, durations: np.ndarray,
                 samples_per_segment: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration (N, 3) on a dense, even-in-each-segment sampling, ends included."""
    states = solve_end_states(waypoints, durations)
    coeffs = coefficients(states, durations)
    u = np.linspace(0.0, 1.0, samples_per_segment)
    seg = np.repeat(np.arange(len(durations)), len(u))
    tau = np.tile(u, len(durations)) * durations[seg]
    vel = horner(derivative_coeffs(coeffs, 1)[seg], tau)
    acc = horner(derivative_coeffs(coeffs, 2)[seg], tau)
    return vel, acc


def _violation(vel: np.ndarray, acc: np.ndarray, alpha: float, limits: Limits) -> float:
    """Largest ratio demand / limit with all times multiplied by alpha (<= 1 means feasible)."""
    v = np.linalg.norm(vel, axis=1).max() / alpha
    a_vec = acc / alpha**2
    a = np.linalg.norm(a_vec, axis=1).max()
    thrust = a_vec + np.array([0.0, 0.0, GRAVITY])
    magnitude = np.linalg.norm(thrust, axis=1)
    tilt = np.degrees(np.arccos(np.clip(thrust[:, 2] / magnitude, -1.0, 1.0))).max()
    return max(v / limits.v_max, a / limits.a_max, tilt / limits.tilt_max_deg,
               magnitude.max() / limits.thrust_accel_max)


def scale_to_limits(waypoints: np.ndarray, durations: np.ndarray, limits: Limits,
                    samples_per_segment: int = 64) -> tuple[np.ndarray, float]:
    """Multiply all durations by one factor so that the tightest limit holds with equality.

    Speed falls as 1/alpha and acceleration as 1/alpha^2; thrust and tilt have no closed form
    (gravity does not scale), so the factor is found by bisection on the sampled demands.
    Returns the new durations and the factor (> 1 slows down, < 1 speeds up).
    """
    factor = 1.0
    # Bisect on a sampling, then make sure on one four times denser (peaks between samples).
    for density in (samples_per_segment, 4 * samples_per_segment):
        vel, acc = peak_demands(waypoints, durations * factor, density)
        if density > samples_per_segment and _violation(vel, acc, 1.0, limits) <= 1.0:
            break
        factor *= _bisect_factor(vel, acc, limits)
    # A peak between the dense samples can exceed theirs by ~(pi/n)^2/2 relative: keep room.
    factor *= 1.0 + SAMPLING_ALLOWANCE
    return durations * factor, float(factor)


def _bisect_factor(vel: np.ndarray, acc: np.ndarray, limits: Limits) -> float:
    """The smallest time factor alpha in [1e-3, 1e6] with every sampled demand within its limit.

    Each limit has a closed form per sample, with b = 1 / alpha^2 (the sampled acceleration
    becomes b a): speed |v| / alpha <= v_max and acceleration b |a| <= a_max directly; thrust
    |b a + g z| <= f_max is a quadratic in b, b^2 |a|^2 + 2 b g a_z + g^2 <= f_max^2; tilt
    atan(b |a_xy| / (b a_z + g)) <= theta is linear in b, b (|a_xy| - tan(theta) a_z) <=
    tan(theta) g (which also keeps the thrust pointing up). The factor is the largest over the
    samples: one pass, exact for the samples (a bisection on them converges to the same)."""
    speed = np.linalg.norm(vel, axis=1).max() / limits.v_max
    a2 = np.einsum("ij,ij->i", acc, acc)
    accel = np.sqrt(np.sqrt(a2.max()) / limits.a_max)
    g, f_max = GRAVITY, limits.thrust_accel_max
    # Thrust: the positive root of the quadratic bounds b; |a| = 0 samples bound nothing.
    moving = a2 > 0.0
    a_z = acc[moving, 2]
    root = (-g * a_z + np.sqrt((g * a_z) ** 2 + a2[moving] * (f_max**2 - g**2))) / a2[moving]
    thrust = 1.0 / np.sqrt(root.min()) if root.size else 0.0
    tan_tilt = np.tan(np.radians(limits.tilt_max_deg))
    lean = np.hypot(acc[:, 0], acc[:, 1]) - tan_tilt * acc[:, 2]
    tilt = np.sqrt(lean.max() / (tan_tilt * g)) if (lean > 0.0).any() else 0.0
    alpha = max(speed, accel, thrust, tilt, 1e-3)
    if alpha > 1e6:
        raise TrajectoryError("no time scaling makes this trajectory feasible")
    return float(alpha)
