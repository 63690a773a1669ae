"""qnav's cascaded PID and simulator against RotorPy's SE3Control and Multirotor, side by side, in one run.

    .venv/bin/python benchmarks/flight.py [--quick] [--full] [--map forest]

Needs the ``bench`` extra's peer: ``.venv/bin/pip install "numpy>=1.26,<2" "rotorpy==3.0.*"``.

Vehicle: the Crazyflie 2.0 (``load_vehicle("crazyflie")``); RotorPy gets the very same parameters
through ``Vehicle.rotorpy_params()`` (aerodynamics off: no drag, no rotor drag, no motor noise).
Every flight starts hovering at the trajectory's start (level, rotors at hover speed).

Trajectories:

1. ``helix 1 m/s``: the bundled ``Helix`` (radius 1 m, pitch 0.5 m, 3 turns, 1 m/s); also
   ``helix 2 m/s``, the same at 2 m/s (4 m/s^2 centripetal): a 2 m/s reference whose demands do
   not depend on qnav's time allocation.
2. ``forest 2 m/s``: qnav's planner on ``maps/forest.txt`` (informed RRT*, 3,000 iterations, seed
   0), then ``build_trajectory`` with ``Limits(v_max=2.0)`` (minimum snap, qnav's time allocation
   and collision repair).
3. ``forest 1 m/s``: the same path with ``v_max=1.0`` (skipped by ``--quick``).

``--map`` plans on another bundled map instead of the forest. Table 0 gives each reference's
duration, length and peaks (speed, acceleration, jerk, tilt of a + g): how hard a "2 m/s"
planned trajectory is depends on qnav's time allocation (its peak acceleration, say), so read
the tracking errors next to those peaks.

Setups:

a. RotorPy's ``SE3Control`` on RotorPy's ``Multirotor``, 100 Hz (RotorPy's default rate), through
   RotorPy's own ``Environment.run`` (``terminate=False``: it flies exactly the trajectory's
   duration). ``a bare`` is the same pair in a plain loop (``SE3Control.update`` then
   ``Multirotor.step`` every 10 ms) without Environment's IMU, motion-capture and estimator
   bookkeeping: the like-for-like timing, and a check that the two agree (column ``notes``).
   ``a bare 500 Hz`` runs SE3Control at qnav's inner-loop rate (the 2 m/s trajectories; all of
   them with ``--full``): whether any advantage of qnav's controller is only its faster loop.
b. qnav's ``CascadedPID`` on RotorPy's ``Multirotor``: every 2 ms the RotorPy state is converted
   to qnav's list (quaternion reordered to w-first), ``CascadedPID.update`` gives rotor speeds,
   and ``Multirotor.step`` integrates 2 ms with them (``solve_ivp``, RK45). The controller runs its
   outer loops itself on every 5th call (100 Hz).
c. qnav's ``simulate`` (the same controller on qnav's fixed-step RK4 dynamics at 500 Hz, with a
   0.5 s hold at the goal after the trajectory).

Measured per trajectory and setup, over the trajectory's duration (t from 0 to ``duration``):
RMS and maximum of |position - desired position| at each simulation step, the desired position
being the trajectory at the same instant; the largest tilt (angle of body z from world z); and
simulated seconds per wall second of the flight loop. ``b vs c`` gives the largest distance
between the flights of (b) and (c) at the same instants: the same controller on the two
simulators, so anything above millimetres would point at a model mismatch (the open-loop models
agree to 1e-6 m over 3 s, ``tests/core/test_flight.py``); ``a bare``'s notes give the same
for the bare loop against Environment. A second table times the pieces alone
(median of 5 repeats): qnav's ``Quadrotor.step`` (2 ms RK4, plain floats) against a numpy-array
version of the same model written here (checked to agree first), ``CascadedPID.update``,
RotorPy's ``Multirotor.step`` at 2 and 10 ms and ``SE3Control.update``.

Fairness notes:

- Same vehicle constants, same trajectories, same start. Each controller uses its own library's
  shipped gains: SE3Control its defaults (RotorPy's, made for this Crazyflie), qnav
  ``qnav_core/control/gains.toml``. SE3Control uses position, velocity, acceleration and yaw of
  the reference (and yaw rate); qnav's controller also uses the jerk (body-rate feed-forward).
- The references for (a bare), (b) and (c) are evaluated for all instants before the timed
  loop (as ``simulate`` does); Environment calls ``trajectory.update`` every step, inside its
  timing, as a RotorPy user would have it. Wall times cover the flight loop only, not planning.
- RotorPy integrates with ``solve_ivp`` RK45 at its default tolerances (rtol 1e-3, atol 1e-6),
  its own default; qnav with one RK4 step per 2 ms. Setup (b) is slow because of RotorPy's
  per-step ``solve_ivp`` call at 500 Hz, not because of qnav's controller (see the second table).
- Timings are wall-clock on whatever else the machine runs: the load average is printed at the
  start and the end; above about 0.5 other work shares the cores and every rate is lower than on
  an idle machine (all setups alike, but not necessarily in the same proportion).

A default run takes one to two minutes on the project's 2-core machine, most of it setup (b)
(``--full`` adds about a minute).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib.metadata import version

import numpy as np

from qnav_core.base.resources import maps_dir
from qnav_core.flight.control import CascadedPID, Reference
from qnav_core.flight.dynamics import Quadrotor, hover_state
from qnav_core.flight.simulate import simulate
from qnav_core.planning import PlannerOptions, PlanningProblem, solve
from qnav_core.trajectory import (
    FlatOutputs,
    Limits,
    Trajectory,
    TrajectoryOptions,
    build_trajectory,
)
from qnav_core.trajectory.analytic import Helix
from qnav_core.vehicles import GRAVITY, Vehicle, load_vehicle
from qnav_core.world.maps import read_map
from qnav_core.world.space import World

try:
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.vehicles.multirotor import Multirotor
except ImportError:  # pragma: no cover - the peer is an optional extra
    sys.exit('RotorPy is missing: .venv/bin/pip install "numpy>=1.26,<2" "rotorpy==3.0.*"')

Flyable = Trajectory | Helix
"""What is flown: anything with ``duration``, ``evaluate(t)`` and RotorPy's ``update(t)``."""

VEHICLE = "crazyflie"
MAP = "forest"
"""The default map; ``--map`` picks another bundled one (e.g. ``maze``)."""
SE3_RATE_HZ = 100.0
PID_RATE_HZ = 500.0
HOLD_S = 0.5
TIMING_REPEATS = 5


@dataclass
class Flight:
    """One flown trajectory, sampled at every simulation step from t = 0 to the duration."""

    t: np.ndarray
    pos: np.ndarray
    quat_wxyz: np.ndarray
    pos_des: np.ndarray
    sim_s: float
    """Simulated seconds the timed loop covered (``simulate`` also flies its hold at the goal)."""
    wall_s: float
    note: str = ""

    @property
    def error(self) -> np.ndarray:
        return np.linalg.norm(self.pos - self.pos_des, axis=1)

    @property
    def tilt_deg(self) -> np.ndarray:
        qx, qy = self.quat_wxyz[:, 1], self.quat_wxyz[:, 2]
        return np.degrees(np.arccos(np.clip(1.0 - 2.0 * (qx**2 + qy**2), -1.0, 1.0)))


def within(t: np.ndarray, duration: float) -> np.ndarray:
    return t <= duration + 1e-9


def step_times(duration: float, rate_hz: float) -> np.ndarray:
    """Step instants k / rate from 0 until the first at or after ``duration``."""
    n = int(math.ceil(duration * rate_hz - 1e-9))
    return np.arange(n + 1) / rate_hz


def rotorpy_hover(vehicle: Vehicle, position: Sequence[float], yaw: float = 0.0) -> dict:
    """RotorPy's state dict for qnav's ``hover_state`` (quaternion x, y, z, w)."""
    s = hover_state(vehicle, position, yaw)
    return {"x": np.array(s[0:3]), "v": np.zeros(3), "q": np.array([s[7], s[8], s[9], s[6]]),
            "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.array(s[13:17])}


def to_qnav(state: dict) -> list[float]:
    """RotorPy's state dict as qnav's state list (quaternion w-first)."""
    x, y, z, w = state["q"].tolist()
    return [*state["x"].tolist(), *state["v"].tolist(), w, x, y, z, *state["w"].tolist(),
            *state["rotor_speeds"].tolist()]


def flat_outputs(ref: FlatOutputs, k: int) -> dict:
    """RotorPy's flat-output dict for sample ``k`` of ``trajectory.evaluate(times)``."""
    return {"x": ref.pos[k], "x_dot": ref.vel[k], "x_ddot": ref.acc[k], "x_dddot": ref.jerk[k],
            "x_ddddot": ref.snap[k], "yaw": float(ref.yaw[k]), "yaw_dot": float(ref.yaw_rate[k])}


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return np.asarray(q)[:, [3, 0, 1, 2]]


# ------------------------------------------------------------------------------- the setups


def fly_se3_environment(trajectory: Flyable, vehicle: Vehicle) -> Flight:
    """(a) SE3Control on Multirotor through RotorPy's Environment at 100 Hz."""
    params = vehicle.rotorpy_params()
    start = trajectory.evaluate(0.0)
    np.random.seed(0)  # Environment's default motion capture draws noise (not fed back here)
    env = Environment(vehicle=Multirotor(params, rotorpy_hover(vehicle, start.pos, float(start.yaw)),
                                         control_abstraction="cmd_motor_speeds", aero=False),
                      controller=SE3Control(params), trajectory=trajectory, wind_profile=None,
                      sim_rate=SE3_RATE_HZ)
    begin = time.perf_counter()
    result = env.run(t_final=trajectory.duration, terminate=False, plot=False)
    wall = time.perf_counter() - begin
    t = np.asarray(result["time"])
    keep = within(t, trajectory.duration)
    return Flight(t[keep], result["state"]["x"][keep], xyzw_to_wxyz(result["state"]["q"][keep]),
                  trajectory.evaluate(t[keep]).pos, float(t[-1]), wall,
                  f"exit: {result['exit'].name.lower()}")


def fly_se3_bare(trajectory: Flyable, vehicle: Vehicle, rate_hz: float = SE3_RATE_HZ) -> Flight:
    """(a bare) SE3Control.update then Multirotor.step, every 1 / ``rate_hz`` seconds."""
    params = vehicle.rotorpy_params()
    times = step_times(trajectory.duration, rate_hz)
    ref = trajectory.evaluate(times)
    flats = [flat_outputs(ref, k) for k in range(len(times))]
    quad = Multirotor(params, rotorpy_hover(vehicle, ref.pos[0], float(ref.yaw[0])),
                      control_abstraction="cmd_motor_speeds", aero=False)
    controller = SE3Control(params)
    dt = 1.0 / rate_hz
    state = {k: np.array(v, dtype=float) for k, v in quad.initial_state.items()}
    states = [state]
    begin = time.perf_counter()
    for k in range(len(times) - 1):
        control = controller.update(times[k], state, flats[k])
        state = quad.step(state, control, dt)
        states.append(state)
    wall = time.perf_counter() - begin
    keep = within(times, trajectory.duration)
    pos = np.array([s["x"] for s in states])
    quat = xyzw_to_wxyz(np.array([s["q"] for s in states]))
    return Flight(times[keep], pos[keep], quat[keep], ref.pos[keep], float(times[-1]), wall)


def fly_pid_rotorpy(trajectory: Flyable, vehicle: Vehicle) -> Flight:
    """(b) qnav's CascadedPID on RotorPy's Multirotor, both every 2 ms."""
    params = vehicle.rotorpy_params()
    times = step_times(trajectory.duration, PID_RATE_HZ)
    ref = trajectory.evaluate(times)
    refs = [Reference(p, v, a, j, y, r) for p, v, a, j, y, r in
            zip(ref.pos.tolist(), ref.vel.tolist(), ref.acc.tolist(), ref.jerk.tolist(),
                ref.yaw.tolist(), ref.yaw_rate.tolist())]
    quad = Multirotor(params, rotorpy_hover(vehicle, ref.pos[0], float(ref.yaw[0])),
                      control_abstraction="cmd_motor_speeds", aero=False)
    controller = CascadedPID(vehicle)
    dt = 1.0 / PID_RATE_HZ
    state = {k: np.array(v, dtype=float) for k, v in quad.initial_state.items()}
    states = [state]
    begin = time.perf_counter()
    for k in range(len(times) - 1):
        command = controller.update(times[k], to_qnav(state), refs[k])
        state = quad.step(state, {"cmd_motor_speeds": np.array(command)}, dt)
        states.append(state)
    wall = time.perf_counter() - begin
    keep = within(times, trajectory.duration)
    pos = np.array([s["x"] for s in states])
    quat = xyzw_to_wxyz(np.array([s["q"] for s in states]))
    return Flight(times[keep], pos[keep], quat[keep], ref.pos[keep], float(times[-1]), wall,
                  saturation_note(controller.saturation))


def fly_qnav(trajectory: Flyable, vehicle: Vehicle) -> Flight:
    """(c) qnav's simulate: CascadedPID on qnav's RK4 dynamics at 500 Hz."""
    log = simulate(trajectory, vehicle, hold_s=HOLD_S)
    keep = within(log.t, trajectory.duration)
    note = saturation_note(log.saturation)
    if not log.held:
        note = f"{note}; not settled at goal".lstrip("; ")
    return Flight(log.t[keep], log.pos[keep], log.quat[keep], log.pos_des[keep], float(log.t[-1]),
                  log.wall_time_s, note)


def saturation_note(saturation: dict) -> str:
    hit = [f"{name} {count}" for name, count in saturation.items() if count]
    return f"saturated: {', '.join(hit)}" if hit else ""


# --------------------------------------------------------------------------- per-step costs


class NumpyQuadrotor:
    """qnav's dynamics model written the usual way, with small numpy arrays: the comparison
    behind ``dynamics.py``'s choice of plain floats. Same state, same RK4 step."""

    def __init__(self, vehicle: Vehicle):
        self.m = vehicle.mass
        self.inertia = np.asarray(vehicle.inertia, dtype=float)
        self.kf, self.tau = vehicle.k_f, vehicle.motor_time_constant
        self.allocation = vehicle.allocation()  # rotor thrusts -> [thrust, tau_x, tau_y, tau_z]
        self.lo, self.hi = vehicle.rotor_speed_min, vehicle.rotor_speed_max
        self.gravity = np.array([0.0, 0.0, -GRAVITY])

    def derivative(self, s: np.ndarray, cmd: np.ndarray) -> np.ndarray:
        qw, qx, qy, qz = s[6:10]
        omega, w = s[10:13], s[13:17]
        wrench = self.allocation @ (self.kf * w * w)
        body_z = np.array([2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)])
        p, q, r = omega
        omega_matrix = np.array([[0.0, -p, -q, -r], [p, 0.0, r, -q], [q, -r, 0.0, p], [r, q, -p, 0.0]])
        out = np.empty(17)
        out[0:3] = s[3:6]
        out[3:6] = wrench[0] / self.m * body_z + self.gravity
        out[6:10] = 0.5 * omega_matrix @ s[6:10]
        out[10:13] = (wrench[1:] - np.cross(omega, self.inertia * omega)) / self.inertia
        out[13:17] = (cmd - w) / self.tau
        return out

    def step(self, s: np.ndarray, command: Sequence[float], dt: float) -> np.ndarray:
        cmd = np.clip(np.asarray(command, dtype=float), self.lo, self.hi)
        k1 = self.derivative(s, cmd)
        k2 = self.derivative(s + 0.5 * dt * k1, cmd)
        k3 = self.derivative(s + 0.5 * dt * k2, cmd)
        k4 = self.derivative(s + dt * k3, cmd)
        out = s + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out[6:10] /= np.linalg.norm(out[6:10])
        return out


def per_call_us(fn: Callable[[int], object], calls: int) -> float:
    """Median over ``TIMING_REPEATS`` of the microseconds per call of ``fn(i)``, i = 0..calls-1."""
    samples = []
    for _ in range(TIMING_REPEATS):
        begin = time.perf_counter()
        for i in range(calls):
            fn(i)
        samples.append((time.perf_counter() - begin) / calls * 1e6)
    return statistics.median(samples)


def component_costs(vehicle: Vehicle) -> list[list[str]]:
    """Rows of the per-step cost table; also checks the numpy model against qnav's."""
    w = vehicle.hover_rotor_speed
    rng = np.random.default_rng(0)
    commands = (w + 40.0 * np.sin(0.7 * 0.002 * np.arange(2000)[:, None] + np.arange(4))
                + rng.normal(0.0, 5.0, (2000, 4)))
    command_lists = commands.tolist()
    dt = 1.0 / PID_RATE_HZ

    quad, quad_np = Quadrotor(vehicle), NumpyQuadrotor(vehicle)
    a = hover_state(vehicle, [0.0, 0.0, 1.0])
    b = np.array(a)
    for c in command_lists:
        a, b = quad.step(a, c, dt), quad_np.step(b, c, dt)
    mismatch = float(np.abs(np.asarray(a) - b)[:13].max())
    if mismatch > 1e-9:
        raise SystemExit(f"numpy model disagrees with qnav's Quadrotor by {mismatch:g}")

    state = [hover_state(vehicle, [0.0, 0.0, 1.0])]

    def qnav_step(i: int) -> None:
        state[0] = quad.step(state[0], command_lists[i], dt)

    state_np = [np.array(hover_state(vehicle, [0.0, 0.0, 1.0]))]

    def numpy_step(i: int) -> None:
        state_np[0] = quad_np.step(state_np[0], commands[i], dt)

    helix = Helix()
    ref = helix.evaluate(np.arange(2000) * dt)
    refs = [Reference(p, v, a_, j, y, r) for p, v, a_, j, y, r in
            zip(ref.pos.tolist(), ref.vel.tolist(), ref.acc.tolist(), ref.jerk.tolist(),
                ref.yaw.tolist(), ref.yaw_rate.tolist())]
    controller = CascadedPID(vehicle)
    hover = hover_state(vehicle, ref.pos[0])

    def pid(i: int) -> None:
        controller.update(i * dt, hover, refs[i])

    params = vehicle.rotorpy_params()
    peer = Multirotor(params, rotorpy_hover(vehicle, [0.0, 0.0, 1.0]), control_abstraction="cmd_motor_speeds",
                      aero=False)
    peer_state = [dict(peer.initial_state)]
    controls = [{"cmd_motor_speeds": c} for c in commands]

    def rotorpy_step(step_dt: float) -> Callable[[int], None]:
        def run(i: int) -> None:
            peer_state[0] = peer.step(peer_state[0], controls[i], step_dt)
        return run

    se3 = SE3Control(params)
    flats = [flat_outputs(ref, k) for k in range(len(ref.t))]
    peer_hover = rotorpy_hover(vehicle, ref.pos[0])

    def se3_update(i: int) -> None:
        se3.update(i * dt, peer_hover, flats[i])

    qnav_us = per_call_us(qnav_step, 2000)
    numpy_us = per_call_us(numpy_step, 500)
    pid_us = per_call_us(pid, 2000)
    rp2_us = per_call_us(rotorpy_step(0.002), 100)
    peer_state[0] = dict(peer.initial_state)
    rp10_us = per_call_us(rotorpy_step(0.01), 100)
    se3_us = per_call_us(se3_update, 300)

    def row(name: str, us: float, step_s: float) -> list[str]:
        return [name, f"{us:.1f}", f"{step_s * 1e3:g}", f"{step_s * 1e6 / us:.1f}"]

    return [
        row("qnav Quadrotor.step (RK4, plain floats)", qnav_us, dt),
        row(f"same model with numpy arrays (agrees to {mismatch:.0e})", numpy_us, dt),
        row("qnav CascadedPID.update", pid_us, dt),
        row("qnav Quadrotor.step + CascadedPID.update", qnav_us + pid_us, dt),
        row("RotorPy Multirotor.step (solve_ivp RK45)", rp2_us, 0.002),
        row("RotorPy Multirotor.step (solve_ivp RK45)", rp10_us, 0.01),
        row("RotorPy SE3Control.update", se3_us, 0.01),
        row("RotorPy Multirotor.step + SE3Control.update", rp10_us + se3_us, 0.01),
        ["numpy arrays / plain floats, step cost", f"{numpy_us / qnav_us:.1f}x", "", ""],
    ]


# --------------------------------------------------------------------------------- driver


def table(title: str, header: list[str], rows: list[list[str]], left: int = 1) -> None:
    """Fixed-width table; the first ``left`` columns and the last are left-aligned."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    left = {*range(left), len(header) - 1}
    print(f"\n{title}")
    print("  ".join(h.ljust(w) if i in left else h.rjust(w) for i, (h, w) in enumerate(zip(header, widths))))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(c.ljust(w) if i in left else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))))


def flight_columns(f: Flight) -> list[str]:
    e = f.error
    return [f"{1e3 * math.sqrt(np.mean(e**2)):.2f}", f"{1e3 * e.max():.2f}",
            f"{f.tilt_deg.max():.1f}", f"{f.sim_s:.1f}", f"{f.wall_s:.1f}", f"{f.sim_s / f.wall_s:.1f}",
            f.note]


def max_gap(a: Flight, b: Flight) -> float:
    """Largest distance between two flights sampled at the same instants (same rate)."""
    n = min(len(a.t), len(b.t))
    if np.abs(a.t[:n] - b.t[:n]).max() > 1e-9:
        raise ValueError("flights sampled at different instants")
    return float(np.linalg.norm(a.pos[:n] - b.pos[:n], axis=1).max())


def gap_at_common_times(env: Flight, bare: Flight) -> float:
    """Environment accumulates its clock; match its samples to the bare loop's by nearest time."""
    idx = np.clip(np.searchsorted(bare.t, env.t - 1e-6), 0, len(bare.t) - 1)
    return float(np.linalg.norm(env.pos - bare.pos[idx], axis=1).max())


def trajectories(map_name: str, quick: bool) -> tuple[list[tuple[str, Flyable]], int]:
    """The helix and the planned map trajectories, with the planner's waypoint count."""
    m = read_map(maps_dir() / f"{map_name}.txt")
    world = World(m)
    r = solve(PlanningProblem.in_world(world, m.start, m.goal),
              PlannerOptions(time_budget=None, max_iterations=3000, seed=0))
    if r.status != "success":
        raise SystemExit(f"planner found no path on {map_name}: {r.message}")
    out: list[tuple[str, Flyable]] = [("helix 1 m/s", Helix()), ("helix 2 m/s", Helix(speed=2.0))]
    for v in (2.0,) if quick else (2.0, 1.0):
        traj = build_trajectory(r.waypoints, world, TrajectoryOptions(limits=Limits(v_max=v)))
        out.append((f"{map_name} {v:g} m/s", traj))
    return out, len(r.waypoints)


def describe(name: str, trajectory: Flyable) -> list[str]:
    """Duration, length and peaks of the reference, sampled every 2 ms."""
    f = trajectory.evaluate(step_times(trajectory.duration, PID_RATE_HZ))
    thrust = f.acc + np.array([0.0, 0.0, GRAVITY])
    tilt = np.degrees(np.arccos(np.clip(thrust[:, 2] / np.linalg.norm(thrust, axis=1), -1.0, 1.0)))
    length = np.linalg.norm(np.diff(f.pos, axis=0), axis=1).sum()
    peak = lambda a: f"{np.linalg.norm(a, axis=1).max():.2f}"  # noqa: E731
    return [name, f"{trajectory.duration:.1f}", f"{length:.1f}", peak(f.vel), peak(f.acc), peak(f.jerk),
            f"{tilt.max():.1f}"]


def progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 1 m/s forest trajectory")
    parser.add_argument("--full", action="store_true", help="SE3Control at 500 Hz on every trajectory")
    parser.add_argument("--map", default=MAP, help=f"bundled map to plan on (default {MAP})")
    args = parser.parse_args()
    start = time.perf_counter()
    vehicle = load_vehicle(VEHICLE)
    print(f"qnav flight benchmark, map {args.map}: {vehicle.name}; RotorPy {version('rotorpy')},"
          f" numpy {np.__version__}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")

    flown, n_waypoints = trajectories(args.map, args.quick)
    table(f"0. References ({args.map}: planner path of {n_waypoints} points, then build_trajectory)",
          ["trajectory", "duration s", "length m", "v max", "a max", "jerk max", "tilt deg"],
          [describe(name, traj) for name, traj in flown])
    rows, gaps, rms, speed = [], [], {}, {}
    for name, traj in flown:
        progress(f"{name}: {traj.duration:.1f} s")
        flights = {}
        progress("  (a) SE3Control on Multirotor, Environment")
        flights["a"] = fly_se3_environment(traj, vehicle)
        progress("  (a) bare loop")
        flights["a bare"] = fly_se3_bare(traj, vehicle)
        gap = gap_at_common_times(flights["a"], flights["a bare"])
        flights["a bare"].note = f"vs Environment: {gap:.1e} m"
        if args.full or name.endswith("2 m/s"):
            progress("  (a) bare loop, 500 Hz")
            flights["a 500"] = fly_se3_bare(traj, vehicle, PID_RATE_HZ)
        progress("  (b) CascadedPID on Multirotor")
        flights["b"] = fly_pid_rotorpy(traj, vehicle)
        progress("  (c) qnav simulate")
        flights["c"] = fly_qnav(traj, vehicle)
        label = f"{name} ({traj.duration:.1f} s)"
        setups = [("a", "a SE3Control / Multirotor, Environment", "100"),
                  ("a bare", "a SE3Control / Multirotor, bare loop", "100"),
                  ("a 500", "a SE3Control / Multirotor, bare loop", "500"),
                  ("b", "b CascadedPID / Multirotor", "500/100"),
                  ("c", "c CascadedPID / qnav simulate", "500/100")]
        for key, setup, rate in setups:
            if key in flights:
                rows.append([label, setup, rate, *flight_columns(flights[key])])
                label = ""
        gaps.append([name, f"{max_gap(flights['b'], flights['c']):.1e}"])
        rms[name] = {k: float(np.sqrt(np.mean(f.error**2))) for k, f in flights.items()}
        speed[name] = flights["c"].sim_s / flights["c"].wall_s

    table("1. Tracking, from hover at the start, over the trajectory's duration (Crazyflie, no wind)",
          ["trajectory", "setup", "Hz", "RMS mm", "max mm", "tilt deg", "sim s", "wall s", "sim/wall",
           "notes"], rows, left=3)
    table("   Same controller on both simulators: largest |pos(b) - pos(c)| at the same instants",
          ["trajectory", "max gap m"], gaps)

    progress("per-step costs")
    table(f"2. Per-step cost, median of {TIMING_REPEATS} repeats (real time x = step length / cost)",
          ["component", "us/call", "step ms", "real time x"], component_costs(vehicle))

    print("\nTargets")
    for name, r in rms.items():
        if name.endswith("2 m/s"):
            ratio = r["b"] / r["a"]
            print(f"  {name}: RMS (b) / RMS (a) = {1e3 * r['b']:.2f} / {1e3 * r['a']:.2f} mm = {ratio:.3f}"
                  f" (target <= 0.5: {'met' if ratio <= 0.5 else 'NOT met'});"
                  f" against SE3Control at 500 Hz {r['b'] / r['a 500']:.3f}")
    slowest = min(speed.values())
    print(f"  qnav simulate (controller in the loop, 500 Hz RK4): {slowest:.1f}x real time at the slowest"
          f" ({', '.join(f'{v:.1f}x' for v in speed.values())}; target >= 20x:"
          f" {'met' if slowest >= 20 else 'NOT met'})")
    print(f"\ntotal {time.perf_counter() - start:.0f} s; load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
