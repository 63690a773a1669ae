"""The simulated drone against analytic physics and RotorPy; the controller on hover, steps,
the helix (with and without wind) and every saturation; each flight on the plain loop and on the
compiled kernel (``tests/core/test_kernel.py`` holds the two equal)."""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from qnav_core.flight.control import CascadedPID, Gains, Mixer, Reference
from qnav_core.flight.dynamics import Quadrotor, hover_state
from qnav_core.flight.simulate import Wind, simulate
from qnav_core.trajectory.analytic import Helix, Setpoint
from qnav_core.vehicles import GRAVITY, load_vehicle, vehicle_names

DT = 1e-3


@pytest.fixture(autouse=True, params=["plain", "compiled"])
def engine(request, monkeypatch):
    """Every test here on both loops: the plain twin (QNAV_JIT=0) and the compiled kernel
    (QNAV_JIT=1; skipped where numba cannot load, but never under CI, which installs it)."""
    monkeypatch.setenv("QNAV_JIT", "0" if request.param == "plain" else "1")
    if request.param == "compiled":
        from qnav_core.flight import jit

        kernel, note = jit.load_kernel()
        if kernel is None:
            if os.environ.get("CI"):
                pytest.fail(f"CI installs the fast extra: {note}")
            pytest.skip(note)
    return request.param


def run(quad: Quadrotor, state, command, seconds: float, dt: float = DT):
    states = [state]
    for _ in range(int(round(seconds / dt))):
        state = quad.step(state, command, dt)
        states.append(state)
    return np.asarray(states)


def rotation(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


@pytest.mark.parametrize("key", vehicle_names())
def test_vehicle_parameters_are_consistent(key):
    v = load_vehicle(key)
    assert v.max_thrust > 1.5 * v.mass * GRAVITY  # can climb and manoeuvre
    assert np.allclose(np.linalg.norm(v.rotor_positions, axis=1), v.arm_length, rtol=1e-5)
    assert v.inertia[2] > v.inertia[0] and v.inertia[2] > v.inertia[1]  # flat body: Izz largest
    assert v.half_size < 0.1 and v.source


def test_free_fall_is_exact():
    quad = Quadrotor(load_vehicle("crazyflie"))
    state = hover_state(quad.vehicle, [0, 0, 10])
    state[13:17] = [0.0] * 4
    log = run(quad, state, [0, 0, 0, 0], 1.5)
    t = np.arange(len(log)) * DT
    assert np.allclose(log[:, 2], 10 - 0.5 * GRAVITY * t**2, atol=1e-9)
    assert np.allclose(log[:, 5], -GRAVITY * t, atol=1e-9)
    assert np.allclose(log[:, [0, 1, 3, 4]], 0.0)


@pytest.mark.parametrize("key", vehicle_names())
def test_hover_needs_exactly_mg(key):
    vehicle = load_vehicle(key)
    w = vehicle.hover_rotor_speed
    assert 4 * vehicle.k_f * w**2 == pytest.approx(vehicle.mass * GRAVITY, rel=1e-12)
    quad = Quadrotor(vehicle)
    log = run(quad, hover_state(vehicle, [1, 2, 3], yaw=0.7), [w] * 4, 3.0)
    assert np.abs(log[:, 0:3] - [1, 2, 3]).max() < 1e-9
    assert np.abs(log[:, 3:6]).max() < 1e-9


def test_pure_yaw_torque_spins_without_translation():
    vehicle = load_vehicle("crazyflie")
    w = vehicle.hover_rotor_speed
    # Same total thrust, opposite pairs faster and slower: a pure yaw torque.
    fast, slow = math.sqrt(w**2 + 2e5), math.sqrt(w**2 - 2e5)
    command = [fast, slow, fast, slow]
    state = hover_state(vehicle, [0, 0, 1])
    state[13:17] = command
    log = run(Quadrotor(vehicle), state, command, 2.0)
    torque = vehicle.k_m * 2 * 2e5 * 2  # dir (+1 on rotors 1, 3): k_m (fast^2 - slow^2) * 2
    t = np.arange(len(log)) * DT
    assert np.allclose(log[:, 12], torque / vehicle.inertia[2] * t, rtol=1e-9, atol=1e-12)
    assert np.abs(log[:, 0:3] - [0, 0, 1]).max() < 1e-9
    assert np.abs(log[:, 10:12]).max() < 1e-12  # no roll or pitch rate


def test_torque_free_tumbling_conserves_angular_momentum():
    vehicle = replace(load_vehicle("crazyflie"), inertia=np.array([1.0e-5, 2.0e-5, 3.0e-5]))
    quad = Quadrotor(vehicle)
    state = hover_state(vehicle, [0, 0, 0])
    state[13:17] = [0.0] * 4
    state[10:13] = [3.0, -2.0, 5.0]
    log = run(quad, state, [0, 0, 0, 0], 3.0)
    inertia = np.diag(vehicle.inertia)
    momentum = np.array([rotation(s[6:10]) @ inertia @ s[10:13] for s in log[::100]])
    energy = np.array([0.5 * s[10:13] @ inertia @ s[10:13] for s in log[::100]])
    assert np.abs(momentum - momentum[0]).max() < 1e-9 * np.linalg.norm(momentum[0]) * 100
    assert np.abs(energy - energy[0]).max() < 1e-8 * energy[0]
    assert np.allclose(np.linalg.norm(log[:, 6:10], axis=1), 1.0, atol=1e-14)


def test_against_rotorpy_multirotor():
    if os.environ.get("CI"):  # CI installs RotorPy: there the cross-check must run, not skip
        import rotorpy.vehicles.multirotor as rotorpy
    else:
        rotorpy = pytest.importorskip("rotorpy.vehicles.multirotor")
    vehicle = load_vehicle("crazyflie")
    params = vehicle.rotorpy_params()
    w = vehicle.hover_rotor_speed
    initial = {"x": np.array([0.0, 0.0, 1.0]), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]),
               "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, w)}
    peer = rotorpy.Multirotor(params, initial_state=initial, control_abstraction="cmd_motor_speeds",
                              aero=False, integrator_kwargs={"method": "RK45", "rtol": 1e-10,
                                                             "atol": 1e-12})
    quad = Quadrotor(vehicle)
    ours = hover_state(vehicle, [0, 0, 1])
    theirs = {k: v.copy() for k, v in initial.items()}
    rng = np.random.default_rng(0)
    dt_control = 0.01
    for k in range(300):  # 3 s of varying rotor commands
        command = w + 40.0 * np.sin(0.7 * k * dt_control + np.arange(4)) + rng.normal(0, 5, 4)
        theirs = peer.step(theirs, {"cmd_motor_speeds": command}, dt_control)
        for _ in range(10):
            ours = quad.step(ours, command, dt_control / 10)
    q_theirs = np.r_[theirs["q"][3], theirs["q"][:3]]  # RotorPy keeps (x, y, z, w)
    if q_theirs @ np.asarray(ours[6:10]) < 0:
        q_theirs = -q_theirs
    assert np.abs(np.asarray(ours[0:3]) - theirs["x"]).max() < 1e-6
    assert np.abs(np.asarray(ours[3:6]) - theirs["v"]).max() < 1e-6
    assert np.abs(np.asarray(ours[6:10]) - q_theirs).max() < 1e-7
    assert np.abs(np.asarray(ours[10:13]) - theirs["w"]).max() < 1e-5
    assert np.abs(np.asarray(ours[13:17]) - theirs["rotor_speeds"]).max() < 1e-5
    assert np.abs(np.asarray(ours[0:3]) - [0, 0, 1]).max() > 0.05  # it really moved


@pytest.mark.parametrize("key", vehicle_names())
def test_hover_holds_within_a_centimetre(key):
    log = simulate(Setpoint(position=(0, 0, 1), duration=6.0, start=(0.2, -0.1, 0.9)),
                   load_vehicle(key), hold_s=100, timeout_s=6.0)
    settled = log.t > 3.0
    assert np.abs(log.pos[settled] - [0, 0, 1]).max() < 0.01


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_one_metre_steps_settle_in_two_seconds(axis):
    target = np.array([0.0, 0.0, 1.0])
    target[axis] += 1.0
    log = simulate(Setpoint(position=tuple(target), duration=4.0, start=(0, 0, 1)),
                   load_vehicle("crazyflie"), hold_s=100, timeout_s=4.0)
    response = log.pos[:, axis] - (1.0 if axis == 2 else 0.0)
    assert response.max() < 1.1  # under 10 % overshoot
    assert np.abs(response[log.t >= 2.0] - 1.0).max() < 0.05  # settled (5 % band) by 2 s


def test_yaw_step_settles():
    log = simulate(Setpoint(position=(0, 0, 1), yaw=1.0, duration=3.0, start=(0, 0, 1)),
                   load_vehicle("crazyflie"), hold_s=100, timeout_s=3.0)
    w, x, y, z = log.quat.T
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    assert yaw.max() < 1.1 and np.abs(yaw[log.t >= 2.0] - 1.0).max() < 0.05


@pytest.mark.parametrize("key", vehicle_names())
def test_helix_tracking(key):
    log = simulate(Helix(), load_vehicle(key), hold_s=0.5)
    assert log.held
    rms = float(np.sqrt(np.mean(log.tracking_error**2)))
    assert rms < 0.03


def test_helix_tracking_in_wind():
    wind = Wind(mean=(1.5, -1.0, 0.0), gust_std=1.0, seed=3)
    log = simulate(Helix(), load_vehicle("crazyflie"), wind=wind, hold_s=0.5)
    rms = float(np.sqrt(np.mean(log.tracking_error**2)))
    assert 0.0 < rms < 0.10
    assert np.abs(log.wind).max() > 1.5  # the wind really blew
    calm = simulate(Helix(), load_vehicle("crazyflie"), hold_s=0.5)
    assert rms > np.sqrt(np.mean(calm.tracking_error**2))  # ... and it made a difference


def test_every_saturation_is_exercised():
    vehicle = load_vehicle("crazyflie")
    # A 6 m step: acceleration, tilt and body-rate limits act (the rate cap lowered to 3 rad/s).
    slow = replace(vehicle, limits=replace(vehicle.limits, command_rate_max=3.0))
    far = simulate(Setpoint(position=(6, 0, 1), yaw=3.0, duration=6.0, start=(0, 0, 1)), slow,
                   gains=Gains.load().with_(pos_i=0.5, pos_i_limit=0.05),
                   hold_s=100, timeout_s=6.0)
    for key in ("accel", "tilt", "rate", "pos_integrator"):
        assert far.saturation[key] > 0, key
    # The command never asks for more than the limit; the attitude loop overshoots it briefly.
    assert far.tilt_deg.max() <= vehicle.limits.command_tilt_max_deg + 10.0
    # Wind against a clamped velocity integrator.
    windy = simulate(Setpoint(position=(0, 0, 1), duration=4.0), vehicle,
                     gains=Gains.load().with_(vel_i_limit=0.05, rate_i=5.0, rate_i_limit=0.01),
                     wind=Wind(mean=(4.0, 0.0, 0.0), gust_std=2.0), hold_s=100, timeout_s=4.0)
    assert windy.saturation["vel_integrator"] > 0 and windy.saturation["rate_integrator"] > 0
    # The mixer: a yaw demand that does not fit is cut first; then thrust gives way to roll.
    mixer = Mixer(vehicle)
    hover = vehicle.mass * GRAVITY
    f = mixer.rotor_thrusts(hover, (0.0, 0.0, 2e-2))
    assert mixer.yaw_limited and not mixer.thrust_limited
    assert all(mixer.f_min - 1e-12 <= v <= mixer.f_max + 1e-12 for v in f)
    assert sum(f) == pytest.approx(hover)  # thrust kept
    f = mixer.rotor_thrusts(0.95 * vehicle.max_thrust, (2e-3, 0.0, 0.0))
    assert mixer.thrust_limited
    torque_x = vehicle.allocation()[1] @ np.array(f)
    assert torque_x == pytest.approx(2e-3, rel=1e-9)  # roll kept, thrust reduced
    assert sum(f) < 0.95 * vehicle.max_thrust
    # ... and in closed loop an aggressive yaw loop drives the mixer into yaw saturation.
    controller = CascadedPID(vehicle, Gains.load().with_(rate_p_z=80.0))
    state = hover_state(vehicle, [0, 0, 1])
    for _ in range(50):
        controller.update(0.0, state, Reference(pos=(0, 0, 1), yaw=3.0))
    assert controller.saturation["mixer_yaw"] > 0


@pytest.mark.parametrize(("inner", "outer"), [(1000, 100), (250, 50)])
def test_loop_rates_are_settings(inner, outer):
    gains = Gains.load().with_(outer_rate_hz=outer)
    log = simulate(Helix(), load_vehicle("crazyflie"), gains, sim_rate_hz=inner, hold_s=0.5)
    assert np.allclose(np.diff(log.t), 1.0 / inner)
    assert log.held and np.sqrt(np.mean(log.tracking_error**2)) < 0.03
