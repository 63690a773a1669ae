"""qnav's minimum-snap trajectories against RotorPy's ``MinSnap``, side by side, in one run.

    .venv/bin/python benchmarks/trajectory.py [--quick] [--seeds 1]

Needs the ``bench`` extra's peer: ``.venv/bin/pip install "numpy>=1.26,<2" "rotorpy==3.0.*"`` (name
the numpy pin too, or pip moves the environment to numpy 2, which qnav does not support).

What is measured (every table from one process, one run):

1. Solve time for 5, 20, 100 and 500 waypoints: seeded random 3D walks (steps uniform in 1-3 m,
   random directions), segment times T_i = L_i / v_avg with v_avg = 1 m/s for both. qnav:
   ``minimum_snap`` (median of 30 calls after a warm-up). RotorPy: the whole ``MinSnap``
   construction (median of 5, 5, 3 and 1 constructions), and separately the time inside its
   three position QPs (x, y, z; cvxopt), taken by wrapping ``cvxopt_solve_qp`` for the run.
   ``--quick`` skips RotorPy at 500 waypoints (one construction takes about two minutes there;
   the whole default run 2.5 to 3.5 minutes on a 2-core machine, depending on what else runs;
   ``--quick`` under 30 s).
2. Snap cost at those equal times: the integral of squared snap summed over the axes, computed
   by this file for both from each library's coefficients, exactly (polynomial products) and by a
   trapezoid on 400 samples of the snap per segment, next to qnav's own reported cost. Both
   libraries' coefficients are checked against their own evaluators (``MinSnap.update``,
   ``Trajectory.evaluate``) at 12 random times ("eval err", largest difference).
3. Total duration under v_max = 2 m/s on the 20-waypoint walk, and the true peaks of each
   trajectory on a dense sampling (512 samples per segment): speed, acceleration, tilt of
   the thrust direction and thrust per unit mass, against qnav's default ``Limits``.
4. qnav's time allocation on the 21-waypoint (20-segment) walk: L-BFGS-B against COBYLA, each in
   fresh processes: the first call (one-off costs included) and warm calls (median of 5 and 3),
   objective J = snap + sum(T), evaluations. Once with the environment's BLAS threads and once
   with ``OPENBLAS_NUM_THREADS=1``: L-BFGS-B's Fortran core is much slower with OpenBLAS threads
   on a 2-core machine whose other core is busy.
5. Robustness on ``maps/window.txt`` and ``maps/maze.txt``: qnav's planner path (informed RRT*,
   3,000 iterations, seed 0; ``--seeds`` adds seeds 1, 2, ...) through each peer's trajectory,
   sampled at most 1 cm apart along the curve, every consecutive pair tested with
   ``World.segments_free`` against the planner's inflated world and against the raw obstacles
   (margin 0). RotorPy has no repair; qnav is shown without (``fit``) and with
   (``build_trajectory``) its repair.

Fairness notes:

- Same problem in tables 1 and 2. RotorPy fixes its segment times to length / v_avg, so qnav is
  given exactly those times; RotorPy's velocity inequality (per axis, one-sided, at segment
  midpoints only) is made inactive with v_max = 100 m/s, so both solve the unconstrained rest-to-
  rest minimum-snap problem, and their costs should agree to solver tolerance.
- RotorPy's construction also solves a fourth QP, for yaw (all zeros here), and builds dense
  constraint matrices in Python; qnav's ``minimum_snap`` does neither. The "xyz QPs" column counts
  only RotorPy's three position solves, the like-for-like (and most favourable to RotorPy) figure.
- Table 3 compares policies rather than solvers: RotorPy's total time is length / v_avg and its
  only speed check is at segment midpoints, so the table shows its v_avg = 1 (its default),
  v_avg = v_max, and a v_avg searched for here so that its true peak speed is v_max (which a
  user of RotorPy would have to do by hand). qnav optimises the time ratios and then scales to
  the tightest of speed, acceleration, tilt and thrust limits; with the last three relaxed to
  near-infinity it is limited by speed alone, the like-for-like row.
- Table 5: RotorPy runs with v_avg = 1 and v_max = 2 m/s; its curve's shape depends only on
  the time ratios (the midpoint inequality is inactive there), so any v_avg gives the same path.
- Timings are wall-clock on whatever else the machine runs: the load average is printed at
  the start and end, and a load above about 0.5 before starting means other work shares the
  cores (e.g. ``benchmarks/planners.py``), which slows both libraries alike.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from math import factorial

import numpy as np

from qnav_core.base.resources import maps_dir
from qnav_core.planning import PlannerOptions, PlanningProblem, solve
from qnav_core.trajectory import (
    GRAVITY,
    TIME_METHODS,
    Limits,
    Trajectory,
    TrajectoryError,
    TrajectoryOptions,
    YawProfile,
    allocate_times,
    build_trajectory,
    fit,
    minimum_snap,
)
from qnav_core.trajectory.timing import MAX_ACCEL_MPS2
from qnav_core.world.maps import read_map
from qnav_core.world.space import World

try:
    import rotorpy.trajectories.minsnap as rp_minsnap
except ImportError:  # pragma: no cover - the peer is an optional extra
    sys.exit('RotorPy is missing: .venv/bin/pip install "numpy>=1.26,<2" "rotorpy==3.0.*"')

SIZES = (5, 20, 100, 500)
ROTORPY_REPEATS = {5: 5, 20: 5, 100: 3, 500: 1}
QNAV_REPEATS = 30
V_AVG = 1.0  # m/s: segment times for tables 1 and 2
V_MAX = 2.0  # m/s: tables 3 and 5
V_MAX_INACTIVE = 100.0  # m/s: RotorPy's midpoint inequality, out of the way in tables 1 and 2
CHECK_SPACING_M = 0.01
MAPS = ("window", "maze")
SPEED_ONLY = Limits(v_max=V_MAX, a_max=MAX_ACCEL_MPS2, tilt_max_deg=89.99, thrust_accel_max=1e6)
"""Only the speed limit acting: the acceleration at the largest the setting allows (50 m/s^2,
out of the way at 2 m/s; the benchmark's 1e6 was refused since the settings got ranges)."""

# ----------------------------------------------------------------------------- polynomials
# Everything below works on ascending-power coefficients (M, 3, 8) in each segment's local time,
# qnav's layout; RotorPy's ``x_poly`` is the same with the powers descending (np.polyval order).


def derivative(coeffs: np.ndarray, order: int) -> np.ndarray:
    """Coefficients of the ``order``-th derivative, same layout, zero padded."""
    n = coeffs.shape[-1]
    falling = np.array([factorial(k) / factorial(k - order) if k >= order else 0.0 for k in range(n)])
    out = np.zeros_like(coeffs)
    out[..., : n - order] = (coeffs * falling)[..., order:]
    return out


def evaluate(coeffs: np.ndarray, seg: np.ndarray, tau: np.ndarray, order: int = 0) -> np.ndarray:
    """(N, 3) values of derivative ``order`` of segment ``seg[i]`` at local time ``tau[i]``."""
    c = derivative(coeffs, order)[seg]  # (N, 3, 8)
    out = c[..., -1].copy()
    for k in range(c.shape[-1] - 2, -1, -1):
        out = out * tau[:, None] + c[..., k]
    return out


def uniform_samples(durations: np.ndarray, per_segment: int) -> tuple[np.ndarray, np.ndarray]:
    """Segment indices and local times: ``per_segment`` even samples per segment, ends included."""
    u = np.linspace(0.0, 1.0, per_segment)
    seg = np.repeat(np.arange(len(durations)), per_segment)
    return seg, np.tile(u, len(durations)) * durations[seg]


def snap_cost_exact(coeffs: np.ndarray, durations: np.ndarray) -> float:
    """Integral of squared snap summed over axes, from the coefficients: for snap sum_j s_j t^j,
    the integral over [0, T] is sum_jk s_j s_k T^(j+k+1) / (j+k+1)."""
    s = derivative(coeffs, 4)[..., :4]  # (M, 3, 4), cubic
    j = np.arange(4)
    power = j[:, None] + j[None, :] + 1
    gram = durations[:, None, None] ** power / power  # (M, 4, 4)
    return float(np.einsum("maj,mjk,mak->", s, gram, s))


def snap_cost_trapezoid(coeffs: np.ndarray, durations: np.ndarray, per_segment: int = 400) -> float:
    seg, tau = uniform_samples(durations, per_segment)
    sq = (evaluate(coeffs, seg, tau, 4) ** 2).sum(axis=1).reshape(len(durations), per_segment)
    h = durations / (per_segment - 1)
    return float(np.sum(h * (sq.sum(axis=1) - 0.5 * (sq[:, 0] + sq[:, -1]))))


def peaks(coeffs: np.ndarray, durations: np.ndarray, per_segment: int = 512) -> dict[str, float]:
    """Largest speed, |acceleration|, tilt of a + g from z (degrees) and |a + g| on a dense sampling."""
    seg, tau = uniform_samples(durations, per_segment)
    vel, acc = evaluate(coeffs, seg, tau, 1), evaluate(coeffs, seg, tau, 2)
    thrust = acc + np.array([0.0, 0.0, GRAVITY])
    magnitude = np.linalg.norm(thrust, axis=1)
    tilt = np.degrees(np.arccos(np.clip(thrust[:, 2] / magnitude, -1.0, 1.0)))
    return {"speed": float(np.linalg.norm(vel, axis=1).max()),
            "accel": float(np.linalg.norm(acc, axis=1).max()),
            "tilt": float(tilt.max()), "thrust": float(magnitude.max())}


def dense_curve(coeffs: np.ndarray, durations: np.ndarray, spacing: float = CHECK_SPACING_M) -> np.ndarray:
    """(N, 3) positions along the whole curve, consecutive ones at most ``spacing`` apart."""
    parts = []
    for i, t in enumerate(durations):
        n = 33
        while True:
            tau = np.linspace(0.0, t, n)
            pos = evaluate(coeffs, np.full(n, i), tau)
            gaps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
            if gaps.max() <= spacing:
                break
            n = max(2 * n, int(np.ceil(1.5 * gaps.sum() / spacing)) + 1)
        parts.append(pos if i == 0 else pos[1:])
    return np.concatenate(parts)


# ------------------------------------------------------------------------------ the peers


class RotorPy:
    """RotorPy's MinSnap with its three position QPs timed (``cvxopt_solve_qp`` wrapped)."""

    def __init__(self) -> None:
        self.qp_seconds: list[float] = []
        original = rp_minsnap.cvxopt_solve_qp

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.qp_seconds.append(time.perf_counter() - start)

        rp_minsnap.cvxopt_solve_qp = timed

    def build(self, waypoints: np.ndarray, v_avg: float, v_max: float):
        """(trajectory or None, construction seconds, xyz-QP seconds, error message or '')."""
        self.qp_seconds.clear()
        start = time.perf_counter()
        try:
            traj = rp_minsnap.MinSnap(waypoints, v_max=v_max, v_avg=v_avg, verbose=False)
            error = ""
        except Exception as exc:  # noqa: BLE001 - a failed QP surfaces as a TypeError on None
            traj, error = None, f"{type(exc).__name__}: {exc}"
        elapsed = time.perf_counter() - start
        return traj, elapsed, sum(self.qp_seconds[:3]), error


def rotorpy_polynomials(traj) -> tuple[np.ndarray, np.ndarray]:
    """Ascending coefficients (M, 3, 8) and the durations RotorPy evaluates them over. (Its
    ``delta_t`` keeps an entry for every input leg, dropped ones included: see ``main``.)"""
    coeffs = np.flip(traj.x_poly, axis=-1)
    return coeffs, np.asarray(traj.delta_t[: len(coeffs)], dtype=float)


def check_rotorpy_layout(traj, rng) -> float:
    """Largest difference between this file's evaluation of RotorPy's coefficients and its own
    ``update`` (position and snap), at random times."""
    coeffs, durations = rotorpy_polynomials(traj)
    knots = np.r_[0.0, np.cumsum(durations)]
    worst = 0.0
    for t in rng.uniform(0.0, knots[-1], 12):
        flat = traj.update(t)
        seg = np.array([min(np.searchsorted(knots, t) - 1, len(durations) - 1)])
        tau = np.array([t - knots[seg[0]]])
        worst = max(worst, np.abs(evaluate(coeffs, seg, tau)[0] - flat["x"]).max(),
                    np.abs(evaluate(coeffs, seg, tau, 4)[0] - flat["x_ddddot"]).max())
    return float(worst)


def check_qnav_layout(coeffs: np.ndarray, durations: np.ndarray, waypoints: np.ndarray, rng) -> float:
    """The same check against qnav's ``Trajectory.evaluate``."""
    knots = np.r_[0.0, np.cumsum(durations)]
    traj = Trajectory(knots, coeffs, waypoints, YawProfile.constant(knots, 0.0))
    t = rng.uniform(0.0, knots[-1], 12)
    seg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(durations) - 1)
    flat = traj.evaluate(t)
    tau = t - knots[seg]
    return float(max(np.abs(evaluate(coeffs, seg, tau) - flat.pos).max(),
                     np.abs(evaluate(coeffs, seg, tau, 4) - flat.snap).max()))


# ------------------------------------------------------------------------------- helpers


def random_walk(n: int, seed: int) -> np.ndarray:
    """(n, 3) waypoints from the origin, steps of 1-3 m in uniformly random directions."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n - 1, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    steps = d * rng.uniform(1.0, 3.0, size=(n - 1, 1))
    return np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])


def leg_lengths(waypoints: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.diff(waypoints, axis=0), axis=1)


def median_seconds(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def ms(seconds: float) -> str:
    return f"{1e3 * seconds:.3g}" if seconds < 0.1 else f"{1e3 * seconds:.0f}"


def table(title: str, header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(header, widths))))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))))


def limit_summary(p: dict[str, float], limits: Limits) -> str:
    """Each demand over qnav's default limit; the largest first (1.00 = binding, > 1 = violated)."""
    ratios = {"speed": p["speed"] / limits.v_max, "accel": p["accel"] / limits.a_max,
              "tilt": p["tilt"] / limits.tilt_max_deg, "thrust": p["thrust"] / limits.thrust_accel_max}
    order = sorted(ratios, key=ratios.get, reverse=True)
    return " ".join(f"{k} {ratios[k]:.2f}" for k in order)


# ------------------------------------------------------------------------------- sections


def solve_and_cost(rotorpy: RotorPy, quick: bool) -> None:
    rng = np.random.default_rng(1)
    time_rows, cost_rows = [], []
    for n in SIZES:
        waypoints = random_walk(n, seed=n)
        durations = leg_lengths(waypoints) / V_AVG
        minimum_snap(waypoints, durations)  # warm up
        t_qnav = median_seconds(lambda w=waypoints, d=durations: minimum_snap(w, d), QNAV_REPEATS)
        coeffs, cost = minimum_snap(waypoints, durations)
        q_exact, q_trap = snap_cost_exact(coeffs, durations), snap_cost_trapezoid(coeffs, durations)
        q_check = check_qnav_layout(coeffs, durations, waypoints, rng)
        if quick and n == SIZES[-1]:
            time_rows.append([str(n), ms(t_qnav), "skipped (--quick)", "-", "-", "-"])
            cost_rows.append([str(n), f"{cost:.6g}", f"{q_exact:.6g}", f"{q_trap:.6g}", "-", "-", "-",
                              f"{q_check:.0e}", "-"])
            continue
        totals, qps, traj, error = [], [], None, ""
        for _ in range(ROTORPY_REPEATS[n]):
            traj, elapsed, qp, error = rotorpy.build(waypoints, V_AVG, V_MAX_INACTIVE)
            totals.append(elapsed)
            qps.append(qp)
        t_rp, t_qp = statistics.median(totals), statistics.median(qps)
        if traj is None:
            time_rows.append([str(n), ms(t_qnav), f"failed after {ms(t_rp)} ({error})", "-", "-", "-"])
            cost_rows.append([str(n), f"{cost:.6g}", f"{q_exact:.6g}", f"{q_trap:.6g}", "failed", "-", "-",
                              f"{q_check:.0e}", "-"])
            continue
        rp_coeffs, rp_durations = rotorpy_polynomials(traj)
        assert np.allclose(rp_durations, durations, rtol=1e-12), "RotorPy used other segment times"
        r_exact = snap_cost_exact(rp_coeffs, rp_durations)
        r_trap = snap_cost_trapezoid(rp_coeffs, rp_durations)
        r_check = check_rotorpy_layout(traj, rng)
        time_rows.append([str(n), ms(t_qnav), f"{ms(t_rp)} (x{ROTORPY_REPEATS[n]})", ms(t_qp),
                          f"{t_rp / t_qnav:.0f}x", f"{t_qp / t_qnav:.0f}x"])
        cost_rows.append([str(n), f"{cost:.6g}", f"{q_exact:.6g}", f"{q_trap:.6g}", f"{r_exact:.6g}",
                          f"{r_trap:.6g}", f"{r_exact / q_exact - 1:+.1e}", f"{q_check:.0e}",
                          f"{r_check:.0e}"])
    table(f"1. Solve time, equal segment times T_i = L_i / {V_AVG:g} m/s (ms; qnav median of {QNAV_REPEATS})",
          ["waypoints", "qnav minimum_snap", "RotorPy MinSnap (runs)", "RotorPy xyz QPs",
           "speed-up", "speed-up vs QPs"], time_rows)
    table("2. Snap cost at those times (integral of |snap|^2, m^2/s^7; exact = from coefficients, trap ="
          " trapezoid, 400 samples/segment)",
          ["waypoints", "qnav reported", "qnav exact", "qnav trap", "RotorPy exact", "RotorPy trap",
           "RotorPy/qnav - 1", "qnav eval err", "RotorPy eval err"], cost_rows)


def durations_under_limits(rotorpy: RotorPy) -> None:
    waypoints = random_walk(20, seed=20)
    length = leg_lengths(waypoints).sum()
    limits = Limits(v_max=V_MAX)
    rows = []

    def rotorpy_row(label: str, v_avg: float) -> dict[str, float] | None:
        traj, _, _, error = rotorpy.build(waypoints, v_avg, V_MAX)
        if traj is None:
            rows.append([label, "failed", "-", "-", "-", "-", "-", error])
            return None
        coeffs, durations = rotorpy_polynomials(traj)
        p = peaks(coeffs, durations)
        mid = evaluate(coeffs, np.arange(len(durations)), 0.5 * durations, 1)
        rows.append([label, f"{durations.sum():.2f}", f"{np.linalg.norm(mid, axis=1).max():.2f}"
                     f" ({mid.max():.2f})", f"{p['speed']:.2f}", f"{p['accel']:.2f}", f"{p['tilt']:.1f}",
                     f"{p['thrust']:.2f}", limit_summary(p, limits)])
        return p

    rotorpy_row("RotorPy v_avg 1 (default)", 1.0)
    rotorpy_row(f"RotorPy v_avg = v_max {V_MAX:g}", V_MAX)
    # The v_avg whose true peak speed is v_max: speed is linear in v_avg while the midpoint
    # inequality is inactive (it is, as midpoint speeds are below the peak).
    traj, _, _, _ = rotorpy.build(waypoints, 1.0, V_MAX_INACTIVE)
    v_star = V_MAX / peaks(*rotorpy_polynomials(traj))["speed"] if traj is not None else float("nan")
    rotorpy_row(f"RotorPy v_avg {v_star:.3f} (peak = v_max)", v_star)
    for label, lim in (("qnav fit, default Limits", limits), ("qnav fit, speed limit only", SPEED_ONLY)):
        traj = fit(waypoints, TrajectoryOptions(limits=lim))
        p = peaks(traj.coeffs, traj.durations)
        rows.append([label, f"{traj.duration:.2f}", "-", f"{p['speed']:.2f}",
                     f"{p['accel']:.2f}", f"{p['tilt']:.1f}", f"{p['thrust']:.2f}", limit_summary(p, limits)])
    table(f"3. Duration under v_max = {V_MAX:g} m/s, 20-waypoint walk ({length:.1f} m); peaks on 512"
          f" samples/segment; last column: demand / qnav's default limit (v {limits.v_max:g} m/s,"
          f" a {limits.a_max:g} m/s^2, tilt {limits.tilt_max_deg:g} deg, thrust {limits.thrust_accel_max:g}"
          " m/s^2)",
          ["trajectory", "duration s", "mid |v| (max v_i)", "peak |v|", "peak |a|", "tilt deg", "|a+g|",
           "demand / limit, largest first"], rows)


ALLOCATION_REPEATS = {"lbfgs": 5, "cobyla": 3}


def allocation_child(method: str) -> None:
    """Run in a fresh process: the first call (one-off costs included), then warm calls; JSON out."""
    waypoints = random_walk(21, seed=21)
    limits = Limits(v_max=V_MAX)
    start = time.perf_counter()
    times, info = allocate_times(waypoints, limits, method=method)
    first = time.perf_counter() - start
    repeats = ALLOCATION_REPEATS[method]
    warm = median_seconds(lambda: allocate_times(waypoints, limits, method=method), repeats)
    print(json.dumps({"first": first, "warm": warm, "evaluations": info["evaluations"],
                      "objective": info["objective"], "total": float(times.sum())}))


def time_allocation() -> None:
    """Each method in fresh processes, with the environment's BLAS threads and with one thread:
    L-BFGS-B's Fortran core calls BLAS on vectors of 20, where OpenBLAS's thread hand-offs
    dominate (more so with the other core busy)."""
    rows, objective = [], {}
    for threads in ("default", "1"):
        env = dict(os.environ)
        if threads == "1":
            env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        label = f"env ({os.environ.get('OPENBLAS_NUM_THREADS', 'unset')})" if threads == "default" else "1"
        for method in TIME_METHODS:
            out = subprocess.run([sys.executable, __file__, "--allocation-child", method], env=env,
                                 capture_output=True, text=True, check=True).stdout
            r = json.loads(out.strip().splitlines()[-1])
            objective.setdefault(method, r["objective"])
            rows.append([method, label, ms(r["first"]), ms(r["warm"]), str(r["evaluations"]),
                         f"{r['objective']:.9g}", f"{r['total']:.4f}",
                         f"{r['objective'] / objective['lbfgs'] - 1:+.1e}"])
    table("4. qnav time allocation, 20 segments, each in a fresh process (ms; warm = median of"
          f" {ALLOCATION_REPEATS['lbfgs']} / {ALLOCATION_REPEATS['cobyla']}), J = snap + sum(T)",
          ["method", "OPENBLAS threads", "first call", "warm", "evaluations", "objective J", "sum(T) s",
           "J / J_lbfgs - 1"], rows)


def robustness(rotorpy: RotorPy, seeds: int) -> None:
    rows, margins = [], set()

    def check(coeffs: np.ndarray, durations: np.ndarray, world: World, raw: World) -> tuple[str, str, str]:
        pos = dense_curve(coeffs, durations)
        a, b = pos[:-1], pos[1:]
        bad = ~world.segments_free(a, b)
        raw_bad = ~raw.segments_free(a, b)
        clearance = world.clearance(pos, boundary=True).min()  # to raw blocks and walls
        return (f"yes ({bad.mean():.1%})" if bad.any() else "no"), ("yes" if raw_bad.any() else "no"), \
            f"{clearance:.3f}"

    for name in MAPS:
        m = read_map(maps_dir() / f"{name}.txt")
        world, raw = World(m), World(m, margin=0.0)
        margins.add(f"{world.margin:g}")
        for seed in range(seeds):
            r = solve(PlanningProblem.in_world(world, m.start, m.goal),
                      PlannerOptions(time_budget=None, max_iterations=3000, seed=seed))
            label = f"{name} s{seed}"
            if r.status != "success":
                rows.append([label, "planner found no path", "-", "-", "-", "-", "-", r.message])
                continue
            w = np.asarray(r.waypoints, dtype=float)
            n_in = str(len(w))
            traj, _, _, error = rotorpy.build(w, 1.0, V_MAX)
            if traj is None:
                rows.append([label, "RotorPy MinSnap", n_in, "failed", "-", "-", "-", error])
            else:
                coeffs, durations = rotorpy_polynomials(traj)
                dropped = len(w) - len(traj.points)
                note = f"{dropped} waypoint(s) dropped (< 0.1 m)" if dropped else ""
                rows.append([label, "RotorPy MinSnap", n_in, str(len(traj.points)), f"{durations.sum():.2f}",
                             *check(coeffs, durations, world, raw), note])
            q = fit(w, TrajectoryOptions(limits=Limits(v_max=V_MAX)))
            rows.append([label, "qnav fit (no repair)", n_in, str(len(q.waypoints)), f"{q.duration:.2f}",
                         *check(q.coeffs, q.durations, world, raw), ""])
            try:
                q = build_trajectory(w, world, TrajectoryOptions(limits=Limits(v_max=V_MAX)))
                rows.append([label, "qnav build_trajectory", n_in, str(len(q.waypoints)), f"{q.duration:.2f}",
                             *check(q.coeffs, q.durations, world, raw),
                             f"{q.info['repair_rounds']} repair round(s)"])
            except TrajectoryError as exc:
                rows.append([label, "qnav build_trajectory", n_in, "failed", "-", "-", "-", "-",
                             str(exc)[:60]])
    table(f"5. Robustness: planner corner points, curve sampled <= {CHECK_SPACING_M * 100:g} cm apart;"
          " 'leaves free space' = inflated world (share of samples), 'hits obstacle' = raw blocks/boundary,"
          f" clearance to raw blocks and walls (planner margin {'/'.join(sorted(margins))} m)",
          ["map seed", "trajectory", "waypoints in", "used", "duration s", "leaves free space",
           "hits obstacle", "min clearance m", "notes"], rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip RotorPy at 500 waypoints (~2 minutes)")
    parser.add_argument("--seeds", type=int, default=1, help="planner seeds per map in table 5")
    parser.add_argument("--allocation-child", choices=TIME_METHODS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.allocation_child:
        allocation_child(args.allocation_child)
        return
    from importlib.metadata import version

    start = time.perf_counter()
    print(f"qnav trajectory benchmark: RotorPy {version('rotorpy')}, cvxopt {version('cvxopt')},"
          f" numpy {np.__version__}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    peer = RotorPy()
    solve_and_cost(peer, args.quick)
    durations_under_limits(peer)
    time_allocation()
    robustness(peer, args.seeds)
    print(f"\ntotal {time.perf_counter() - start:.0f} s; load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
