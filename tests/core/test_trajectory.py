"""Minimum snap against an independent dense KKT solve; continuity, rest, interpolation, limits,
collision repair, time allocation and yaw."""

from __future__ import annotations

from math import factorial

import numpy as np
import pytest
from brute import brute_inside

from qnav_core.base.errors import OptionsError
from qnav_core.trajectory import (
    GRAVITY,
    Limits,
    TrajectoryError,
    TrajectoryOptions,
    allocate_times,
    build_trajectory,
    colliding_segments,
    fit,
    minimum_snap,
)
from qnav_core.trajectory.minsnap import snap_cost, snap_cost_gradient, solve_end_states
from qnav_core.world.maps import parse_text
from qnav_core.world.space import World


def dense_minimum_snap(waypoints: np.ndarray, durations: np.ndarray):
    """Reference: the constrained QP over all 8M coefficients per axis, solved as one dense KKT
    system (passes every waypoint, rest at both ends, derivatives 1-6 continuous)."""
    m, n = len(durations), 8 * len(durations)
    q = np.zeros((n, n))
    for i, t in enumerate(durations):
        for k in range(4, 8):
            for j in range(4, 8):
                ck, cj = factorial(k) / factorial(k - 4), factorial(j) / factorial(j - 4)
                q[8 * i + k, 8 * i + j] = ck * cj * t ** (k + j - 7) / (k + j - 7)

    def row(seg: int, order: int, tau: float) -> np.ndarray:
        r = np.zeros(n)
        for k in range(order, 8):
            r[8 * seg + k] = factorial(k) / factorial(k - order) * tau ** (k - order)
        return r

    coeffs = []
    for axis in range(3):
        rows, rhs = [], []
        for i in range(m):
            rows += [row(i, 0, 0.0), row(i, 0, durations[i])]
            rhs += [waypoints[i, axis], waypoints[i + 1, axis]]
        for order in (1, 2, 3):
            rows += [row(0, order, 0.0), row(m - 1, order, durations[-1])]
            rhs += [0.0, 0.0]
        for i in range(m - 1):
            for order in range(1, 7):
                rows.append(row(i, order, durations[i]) - row(i + 1, order, 0.0))
                rhs.append(0.0)
        a = np.array(rows)
        kkt = np.block([[2 * q, a.T], [a, np.zeros((len(a), len(a)))]])
        solution = np.linalg.solve(kkt, np.r_[np.zeros(n), rhs])
        coeffs.append(solution[:n].reshape(m, 8))
    c = np.stack(coeffs, axis=1)
    cost = sum(c[:, a, :].ravel() @ q @ c[:, a, :].ravel() for a in range(3))
    return c, cost


def random_case(rng, segments: int):
    waypoints = np.cumsum(rng.normal(size=(segments + 1, 3)) * 2.0, axis=0)
    return waypoints, rng.uniform(0.4, 3.0, size=segments)


@pytest.mark.parametrize("segments", [1, 2, 3, 5, 8, 13, 21, 30])
def test_matches_dense_kkt_solution(segments):
    rng = np.random.default_rng(segments)
    waypoints, durations = random_case(rng, segments)
    coeffs, cost = minimum_snap(waypoints, durations)
    ref_coeffs, ref_cost = dense_minimum_snap(waypoints, durations)
    scale = np.abs(ref_coeffs).max()
    assert np.abs(coeffs - ref_coeffs).max() <= 1e-6 * scale
    assert cost == pytest.approx(ref_cost, rel=1e-6)
    # The time allocation's own cost (end states, entry-major products) against the same KKT.
    assert snap_cost(solve_end_states(waypoints, durations), durations) == pytest.approx(
        ref_cost, rel=1e-6)


def poly_derivative_at(c: np.ndarray, order: int, tau: float) -> np.ndarray:
    """Independent evaluation of the order-th derivative of ascending coefficients (3, 8)."""
    return np.array([np.polynomial.polynomial.polyval(tau, np.polynomial.polynomial.polyder(ci, order))
                     for ci in c])


def test_continuity_rest_and_interpolation():
    rng = np.random.default_rng(0)
    waypoints, durations = random_case(rng, 12)
    coeffs, _ = minimum_snap(waypoints, durations)
    for i in range(12):
        assert np.allclose(poly_derivative_at(coeffs[i], 0, 0.0), waypoints[i], atol=1e-9)
        assert np.allclose(poly_derivative_at(coeffs[i], 0, durations[i]), waypoints[i + 1], atol=1e-9)
    for i in range(11):
        for order in range(0, 7):
            left = poly_derivative_at(coeffs[i], order, durations[i])
            right = poly_derivative_at(coeffs[i + 1], order, 0.0)
            scale = max(1.0, np.abs(left).max())
            assert np.allclose(left, right, atol=1e-6 * scale), (i, order)
    for order in (1, 2, 3):
        assert np.allclose(poly_derivative_at(coeffs[0], order, 0.0), 0.0, atol=1e-9)
        assert np.allclose(poly_derivative_at(coeffs[-1], order, durations[-1]), 0.0, atol=1e-9)


def test_cost_gradient_matches_finite_differences():
    rng = np.random.default_rng(3)
    waypoints, durations = random_case(rng, 7)

    def optimal_cost(t):
        return snap_cost(solve_end_states(waypoints, t), t)

    grad = snap_cost_gradient(solve_end_states(waypoints, durations), durations)
    for i in range(7):
        h = 1e-4 * durations[i]  # smaller steps drown in the solve's rounding (cost ~ T^-7)
        up, down = durations.copy(), durations.copy()
        up[i] += h
        down[i] -= h
        numeric = (optimal_cost(up) - optimal_cost(down)) / (2 * h)
        assert grad[i] == pytest.approx(numeric, rel=1e-4)


def test_time_allocation_methods_agree_and_respect_the_bound():
    rng = np.random.default_rng(4)
    waypoints, _ = random_case(rng, 6)
    limits = Limits(v_max=1.5)
    t_min = np.linalg.norm(np.diff(waypoints, axis=0), axis=1) / 1.5
    lbfgs, info_l = allocate_times(waypoints, limits, method="lbfgs")
    cobyla, info_c = allocate_times(waypoints, limits, method="cobyla")
    assert np.all(lbfgs >= t_min - 1e-12) and np.all(cobyla >= t_min - 1e-12)
    assert info_l["objective"] <= info_c["objective"] * (1 + 1e-3)

    def objective(t):
        return snap_cost(solve_end_states(waypoints, t), t) + t.sum()

    # A local optimum: no small admissible perturbation improves on it.
    for _ in range(20):
        bumped = np.maximum(lbfgs * (1 + 0.01 * rng.normal(size=6)), t_min)
        assert objective(bumped) >= info_l["objective"] - 1e-9


def test_limits_hold_everywhere_after_scaling():
    rng = np.random.default_rng(5)
    waypoints, _ = random_case(rng, 9)
    limits = Limits(v_max=1.7, a_max=2.5, tilt_max_deg=20.0, thrust_accel_max=11.0)
    trajectory = fit(waypoints, TrajectoryOptions(limits=limits))
    f = trajectory.evaluate(np.linspace(0, trajectory.duration, 20_001))
    speed = np.linalg.norm(f.vel, axis=1).max()
    accel = np.linalg.norm(f.acc, axis=1).max()
    thrust = f.acc + [0, 0, GRAVITY]
    tilt = np.degrees(np.arccos(thrust[:, 2] / np.linalg.norm(thrust, axis=1))).max()
    ratios = [speed / 1.7, accel / 2.5, tilt / 20.0, np.linalg.norm(thrust, axis=1).max() / 11.0]
    assert max(ratios) <= 1.0 + 1e-6
    assert max(ratios) >= 0.99  # the tightest limit is met: no time wasted


L_MAP = """boundary 0 0 0 10 10 3
# an L-shaped corridor 1 m wide: along x at y 0-1, then up y at x 9-10
block 0 1 0 9 10 3
"""


def leaves_free_space(world: World, samples: np.ndarray) -> bool:
    outside = ~np.all((samples > world.bound_lo) & (samples < world.bound_hi), axis=1)
    return bool(brute_inside(samples, world.lo, world.hi).any() or outside.any())


def test_collision_repair_on_an_l_shaped_corridor():
    world = World(parse_text(L_MAP), 0.25)  # free: y 0.25-0.75, then x 9.25-9.75
    waypoints = np.array([[1.0, 0.5, 1.5], [9.5, 0.5, 1.5], [9.5, 9.0, 1.5]])
    assert world.path_free(waypoints)
    naive = fit(waypoints, TrajectoryOptions(max_leg=None))
    assert colliding_segments(naive, world).size > 0  # the polynomial swings wide of the corner
    assert leaves_free_space(world, naive.evaluate(np.linspace(0, naive.duration, 5000)).pos)
    repaired = build_trajectory(waypoints, world, TrajectoryOptions(max_leg=None))
    assert repaired.info["inserted_waypoints"] > 0
    samples = repaired.evaluate(np.linspace(0, repaired.duration, 20_000)).pos
    assert not leaves_free_space(world, samples)
    for p in waypoints:  # still passes every original waypoint
        assert np.min(np.linalg.norm(repaired.waypoints - p, axis=1)) < 1e-12
    with pytest.raises(TrajectoryError, match="after 0 rounds"):
        build_trajectory(waypoints, world, TrajectoryOptions(max_repairs=0, max_leg=None))
    # Split legs (the default) keep the curve close to the path: clean here without repairs.
    split = build_trajectory(waypoints, world)
    assert not leaves_free_space(world, split.evaluate(np.linspace(0, split.duration, 20_000)).pos)


def test_evaluate_api_and_holding_past_the_end():
    rng = np.random.default_rng(6)
    waypoints, _ = random_case(rng, 3)
    trajectory = fit(waypoints, TrajectoryOptions())
    one = trajectory.evaluate(trajectory.duration / 3)
    many = trajectory.evaluate(np.array([trajectory.duration / 3]))
    assert one.pos.shape == (3,) and np.allclose(one.pos, many.pos[0])
    assert np.allclose(trajectory.evaluate(0.0).pos, waypoints[0])
    late = trajectory.evaluate(trajectory.duration + 5.0)
    assert np.allclose(late.pos, waypoints[-1]) and np.allclose(late.vel, 0.0)
    flat = trajectory.update(1.0)
    assert set(flat) == {"x", "x_dot", "x_ddot", "x_dddot", "x_ddddot", "yaw", "yaw_dot"}
    # Finite differences of position give the velocity (independent of the derivative table).
    t = np.linspace(0.1, trajectory.duration - 0.1, 50)
    h = 1e-6
    numeric = (trajectory.evaluate(t + h).pos - trajectory.evaluate(t - h).pos) / (2 * h)
    assert np.allclose(numeric, trajectory.evaluate(t).vel, atol=1e-5)


def test_yaw_modes():
    waypoints = np.array([[0.0, 0, 1], [2, 0, 1], [2, 2, 1], [0, 2, 1], [0, 2, 3]])
    constant = fit(waypoints, TrajectoryOptions(yaw="constant", yaw0=0.5))
    assert np.allclose(constant.evaluate(np.linspace(0, constant.duration, 50)).yaw, 0.5)
    follow = fit(waypoints, TrajectoryOptions(yaw="follow"))
    knots_yaw = follow.evaluate(follow.knots).yaw
    # Each knot faces along the next leg: 0, +90, 180 degrees; the vertical leg keeps 180.
    assert np.allclose(knots_yaw, [0, np.pi / 2, np.pi, np.pi, np.pi])
    t = np.linspace(0.01, follow.duration - 0.01, 400)
    h = 1e-6
    numeric = (follow.evaluate(t + h).yaw - follow.evaluate(t - h).yaw) / (2 * h)
    assert np.allclose(numeric, follow.evaluate(t).yaw_rate, atol=1e-5)
    assert np.all(np.abs(np.diff(follow.evaluate(t).yaw)) < 0.1)  # smooth, no jumps
    with pytest.raises(OptionsError, match="--yaw"):
        TrajectoryOptions(yaw="spin")


def test_bad_inputs():
    with pytest.raises(TrajectoryError, match="two distinct"):
        build_trajectory(np.array([[1.0, 1, 1], [1.0, 1, 1]]))
    with pytest.raises(ValueError, match="durations"):
        minimum_snap(np.zeros((3, 3)), np.array([1.0]))
    with pytest.raises(OptionsError, match="hover"):
        Limits(thrust_accel_max=9.0)


@pytest.mark.parametrize("name", ["window", "forest", "maze"])
def test_planned_paths_become_clean_trajectories(name):
    from qnav_core.base.resources import maps_dir
    from qnav_core.planning import PlannerOptions, PlanningProblem, solve
    from qnav_core.world.maps import read_map

    world = World(read_map(maps_dir() / f"{name}.txt"))
    result = solve(PlanningProblem.in_world(world, world.map.start, world.map.goal),
                   PlannerOptions(time_budget=None, max_iterations=3000, seed=2))
    trajectory = build_trajectory(result.waypoints, world)
    samples = trajectory.evaluate(np.linspace(0, trajectory.duration, 40_000)).pos
    assert not leaves_free_space(world, samples)
    assert np.allclose(samples[0], world.map.start) and np.allclose(samples[-1], world.map.goal)


LONG_LEG = '''
import numpy as np
from qnav_core.trajectory.build import build_trajectory
traj = build_trajectory(np.array([[0.0, 0, 5], [20_000.0, 0, 5]]))
print(traj.n_segments, traj.duration)
'''


def test_a_long_leg_is_split_by_what_the_limits_need():
    """A 20 km corridor leg was 20,000 one-metre segments (still allocating times after 120 s;
    a 2,000 km one took 5.5 GB): short pieces only where the drone speeds up and slows down
    now, within the stated segment bound, in 500 MB, and still flown at about v_max."""
    from tools import run_memory_limited

    from qnav_core.trajectory.build import MAX_END_PIECES, MAX_PIECE_M, leg_fractions

    done = run_memory_limited(LONG_LEG, megabytes=500, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    segments, duration = done.stdout.split()
    bound = 2 * MAX_END_PIECES + 20_000 / MAX_PIECE_M + 2 * np.log2(MAX_PIECE_M) + 2
    assert int(segments) <= bound and int(segments) < 1000
    assert 10_000 <= float(duration) < 10_000 * 1.01  # 20 km at 2 m/s
    # Legs of the bundled maps' size are split exactly as before: equal 1 m pieces.
    assert np.array_equal(leg_fractions(255.5, 1.0, 0.5), np.arange(1, 257) / 256)
    t = leg_fractions(2e6, 1.0, 0.5)
    assert t[-1] == 1.0 and np.all(np.diff(t) > 0) and len(t) < 2e6 / MAX_PIECE_M + 200


OVERLONG_MISSION = '''
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.world.maps import parse_text
map_ = parse_text("boundary -1000000 0 0 1000000 10 10\\nstart -999995 5 5\\ngoal 999995 5 5\\n",
                  "long.txt")
print(run_mission(map_, options=MissionOptions()).report.message)
'''


def test_a_flight_too_long_to_fly_is_refused_before_any_fitting():
    """A straight 2,000 km leg is within the coordinate limits, but no flight of it fits the
    3600 s cap even at v_max: refused at once from its length (it was 31,000 segments and
    minutes of fitting), in 500 MB."""
    from tools import run_memory_limited

    done = run_memory_limited(OVERLONG_MISSION, megabytes=500, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    message = done.stdout.strip()
    # 1,999,990 m at 2 m/s is 999,995 s.
    assert "2000 km" in message and "999995 s" in message and "3600 s" in message


def _brute_factor(vel, acc, limits) -> float:
    """The smallest feasible time factor by bisection on the demands' definitions (degrees,
    arccos), independent of the closed form."""
    def worst(alpha):
        a = acc / alpha**2
        thrust = a + [0.0, 0.0, GRAVITY]
        magnitude = np.linalg.norm(thrust, axis=1)
        tilt = np.degrees(np.arccos(np.clip(thrust[:, 2] / magnitude, -1, 1)))
        return max(np.linalg.norm(vel, axis=1).max() / alpha / limits.v_max,
                   np.linalg.norm(a, axis=1).max() / limits.a_max,
                   tilt.max() / limits.tilt_max_deg, magnitude.max() / limits.thrust_accel_max)
    lo, hi = 1e-4, 1e4
    for _ in range(200):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if worst(mid) > 1.0 else (lo, mid)
    return hi


@pytest.mark.parametrize("limits", [
    Limits(v_max=0.5, a_max=40.0, tilt_max_deg=80.0, thrust_accel_max=40.0),   # speed binds
    Limits(v_max=30.0, a_max=0.5, tilt_max_deg=80.0, thrust_accel_max=40.0),   # acceleration
    Limits(v_max=30.0, a_max=40.0, tilt_max_deg=3.0, thrust_accel_max=40.0),   # tilt
    Limits(v_max=30.0, a_max=40.0, tilt_max_deg=80.0, thrust_accel_max=9.9),   # thrust
])
def test_time_scale_factor_has_its_closed_form(limits):
    from qnav_core.trajectory.timing import _bisect_factor, peak_demands

    rng = np.random.default_rng(11)
    for _ in range(5):
        waypoints, _ = random_case(rng, 7)
        vel, acc = peak_demands(waypoints, rng.uniform(0.2, 3.0, len(waypoints) - 1))
        assert _bisect_factor(vel, acc, limits) == pytest.approx(
            _brute_factor(vel, acc, limits), rel=1e-9)


def test_chained_pieces_are_each_piece_in_turn_and_rest_at_the_joins():
    """``chain``: at every time, the chained trajectory is the piece that owns that time,
    evaluated at its own local time (checked against each piece directly)."""
    from qnav_core.trajectory import build_trajectory, chain

    legs = [np.array([[0, 0, 0], [0, 0, 1.0]]), np.array([[0, 0, 1.0], [2, 1, 1], [4, 0, 1.5]]),
            np.array([[4, 0, 1.5], [4, 0, 0.2]])]
    pieces = [build_trajectory(w) for w in legs]
    whole = chain(pieces)
    assert whole.duration == pytest.approx(sum(p.duration for p in pieces))
    assert whole.n_segments == sum(p.n_segments for p in pieces)
    t0 = 0.0
    for piece in pieces:
        local = np.linspace(0.0, piece.duration, 50)
        mine, theirs = whole.evaluate(t0 + local), piece.evaluate(local)
        for field in ("pos", "vel", "acc", "jerk"):
            assert np.allclose(getattr(mine, field), getattr(theirs, field), atol=1e-9), field
        assert np.abs(theirs.vel[[0, -1]]).max() < 1e-9  # each piece starts and ends at rest
        t0 += piece.duration
    joined = np.vstack([pieces[0].waypoints] + [p.waypoints[1:] for p in pieces[1:]])
    assert np.array_equal(whole.waypoints, joined)
    assert all(any(np.all(whole.waypoints == leg[-1], axis=1)) for leg in legs)  # joins kept


def _zigzag(n: int = 9) -> np.ndarray:
    rng = np.random.default_rng(4)
    return np.cumsum(np.r_[np.zeros((1, 3)), rng.uniform(0.5, 2.0, (n - 1, 3))
                           * rng.choice([-1, 1], (n - 1, 3))], axis=0)


def test_known_durations_are_kept_and_the_rest_is_optimal():
    """A re-fit keeps the durations it is given (away from the changed segments) and optimises
    the others: the objective's gradient over the free log-durations, by central differences
    of the snap cost itself (not the analytic gradient the optimiser used), is zero."""
    from qnav_core.trajectory.timing import FREED_NEIGHBOURS, Limits, allocate_times

    waypoints, limits = _zigzag(), Limits()
    full, _ = allocate_times(waypoints, limits)
    initial = full * 1.1  # known, but not the optimum: kept anyway where fixed
    initial[3] = np.nan
    times, _ = allocate_times(waypoints, limits, initial=initial)
    free = np.zeros(len(times), dtype=bool)
    free[3 - FREED_NEIGHBOURS:3 + FREED_NEIGHBOURS + 1] = True
    assert np.array_equal(times[~free], initial[~free])

    def cost(log_t: np.ndarray) -> float:
        t = np.exp(log_t)
        return snap_cost(solve_end_states(waypoints, t), t) + t.sum()

    log_t, h = np.log(times), 1e-6
    scale = cost(log_t)
    for i in np.flatnonzero(free):
        up, down = log_t.copy(), log_t.copy()
        up[i] += h
        down[i] -= h
        assert abs(cost(up) - cost(down)) / (2 * h) / scale < 1e-4


def test_every_duration_known_is_no_optimisation():
    from qnav_core.trajectory.timing import Limits, allocate_times

    waypoints, limits = _zigzag(), Limits()
    full, _ = allocate_times(waypoints, limits)
    times, info = allocate_times(waypoints, limits, initial=full)
    assert np.array_equal(times, full) and info["evaluations"] == 1  # the objective's scale only


def test_known_durations_match_segments_by_their_ends():
    from qnav_core.trajectory import TrajectoryOptions
    from qnav_core.trajectory.build import build_trajectory, known_durations

    waypoints = _zigzag(5)
    before = build_trajectory(waypoints, options=TrajectoryOptions(max_leg=None))
    assert np.array_equal(before.waypoints, waypoints)
    moved = waypoints.copy()
    moved[2] += 0.3  # segments 1 and 2 change, 0 and 3 do not
    known = known_durations(before, moved)
    assert np.isnan(known[[1, 2]]).all()
    assert np.array_equal(known[[0, 3]], before.info["allocated_s"][[0, 3]])


def test_the_time_allocation_runs_blas_on_one_thread_and_restores_it(monkeypatch):
    """scipy's OpenBLAS spins its second thread in L-BFGS-B's tiny products (a busy core made
    the city's allocation 10x slower): while the optimiser runs, every BLAS pool has one thread;
    after it, as many as before."""
    from threadpoolctl import threadpool_info

    from qnav_core.trajectory import timing

    def threads() -> list[int]:
        return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]

    seen = []
    solve = timing.solve_end_states

    def watched(waypoints, durations):
        seen.append(threads())
        return solve(waypoints, durations)

    import scipy.optimize  # noqa: F401 - its OpenBLAS loaded before counting the threads

    before = threads()
    monkeypatch.setattr(timing, "solve_end_states", watched)
    timing.allocate_times(_zigzag(), timing.Limits())
    inside = seen[1:-1]  # not the scale before the optimiser nor the objective reported after it
    assert inside and all(pools and set(pools) == {1} for pools in inside)
    assert threads() == before
