"""The compiled flight kernel against its plain twin (the same states to 1e-9 over whole flights),
its dynamics against RotorPy, and the ways it steps aside: QNAV_JIT=0, numba missing or built for
another numpy, no writable cache folder, a cold cache (compiled in the background)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from qnav_core.base.resources import maps_dir
from qnav_core.flight import compiled, jit
from qnav_core.flight.control import Gains
from qnav_core.flight.dynamics import Quadrotor, hover_state
from qnav_core.flight.simulate import Wind, simulate
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.trajectory.analytic import Helix, Setpoint
from qnav_core.vehicles import GRAVITY, load_vehicle

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ("pos", "vel", "quat", "omega", "rotor_speeds")


def _kernel():
    """The kernel module; skipped where numba is missing (never under CI, which installs it)."""
    kernel, note = jit.load_kernel()
    if kernel is None:
        if os.environ.get("CI"):
            pytest.fail(f"CI installs the fast extra: {note}")
        pytest.skip(note)
    return kernel


@pytest.fixture(scope="module")
def window():
    """The window map's flown trajectory (seeded, a fixed number of iterations)."""
    m = run_mission(maps_dir() / "window.txt", MissionOptions.of(iterations=600, time_budget=None))
    assert m.trajectory is not None, m.report.message
    return m.trajectory


def twins(monkeypatch, trajectory, *args, **kwargs):
    """The same flight on the plain twin and on the compiled kernel."""
    _kernel()
    logs = []
    for mode, engine in (("0", "plain"), ("1", "compiled")):
        monkeypatch.setenv("QNAV_JIT", mode)
        logs.append(simulate(trajectory, *args, **kwargs))
        assert logs[-1].engine == engine, logs[-1].notes
    return logs


def assert_same_flight(plain, fast, tolerance: float = 1e-9) -> None:
    assert len(plain.t) == len(fast.t) and plain.held == fast.held
    assert plain.hold_start_s == fast.hold_start_s
    for name in FIELDS:
        assert np.abs(getattr(plain, name) - getattr(fast, name)).max() <= tolerance, name
    for name in ("pos_des", "vel_des", "yaw_des", "wind"):  # the same reference and air, exactly
        assert np.array_equal(getattr(plain, name), getattr(fast, name)), name
    assert plain.saturation == fast.saturation


def test_the_kernels_gravity_is_the_vehicles():
    assert _kernel().GRAVITY == GRAVITY


@pytest.mark.parametrize("drone", ["crazyflie", "tello"])
@pytest.mark.parametrize("wind", [None, Wind(mean=(1.0, -0.5, 0.2), gust_std=0.8, seed=4)],
                         ids=["still", "gusts"])
def test_a_whole_flight_of_a_bundled_map_is_the_twins(monkeypatch, window, drone, wind):
    runs = []
    original = compiled._run
    monkeypatch.setattr(compiled, "_run", lambda *a, **k: runs.append(a[1]) or original(*a, **k))
    plain, fast = twins(monkeypatch, window, load_vehicle(drone), wind=wind)
    assert len(runs) == 1 and runs[0].sampled.shape == (0, 14)  # the polynomial, in the kernel
    assert plain.held and len(plain.t) > 4000
    assert_same_flight(plain, fast)
    assert all(note.startswith("compiled the flight kernel in") for note in fast.notes)


class YawStep:
    """Hover at (0, 0, 1) facing x, then turn to 3 rad at 0.5 s: a yaw demand the mixer cuts."""

    duration = 3.0

    def evaluate(self, t):
        out = Setpoint(position=(0, 0, 1), yaw=3.0, duration=self.duration).evaluate(t)
        out.yaw[np.asarray(t) < 0.5] = 0.0
        return out


def test_a_sampled_reference_and_every_saturation_are_the_twins(monkeypatch):
    vehicle = load_vehicle("crazyflie")
    slow = replace(vehicle, limits=replace(vehicle.limits, command_rate_max=3.0))
    far = twins(monkeypatch, Setpoint(position=(6, 0, 1), yaw=3.0, duration=6.0, start=(0, 0, 1)),
                slow, Gains.load().with_(pos_i=0.5, pos_i_limit=0.05), hold_s=100, timeout_s=6.0)
    windy = twins(monkeypatch, Setpoint(position=(0, 0, 1), duration=4.0), vehicle,
                  Gains.load().with_(vel_i_limit=0.05, rate_i=5.0, rate_i_limit=0.01),
                  wind=Wind(mean=(4.0, 0.0, 0.0), gust_std=2.0), hold_s=100, timeout_s=4.0)
    yawing = twins(monkeypatch, YawStep(), vehicle, Gains.load().with_(rate_p_z=80.0),
                   hold_s=100, timeout_s=3.0)
    helix = twins(monkeypatch, Helix(), load_vehicle("tello"), sim_rate_hz=1000.0, hold_s=0.5)
    for plain, fast in (far, windy, yawing, helix):
        assert_same_flight(plain, fast)
    counted = {k for plain, _ in (far, windy, yawing) for k, v in plain.saturation.items() if v}
    assert {"accel", "tilt", "rate", "pos_integrator", "vel_integrator", "rate_integrator",
            "mixer_yaw"} <= counted


def test_an_object_with_a_polynomials_fields_but_its_own_evaluate_is_flown_as_it_says(
        monkeypatch, window):
    class Shifted:
        knots, coeffs, yaw_profile, duration = (window.knots, window.coeffs, window.yaw_profile,
                                                window.duration)

        def evaluate(self, t):
            out = window.evaluate(t)
            out.pos[..., 2] += 0.1
            return out

    plain, fast = twins(monkeypatch, Shifted(), load_vehicle("crazyflie"))
    assert_same_flight(plain, fast)


def test_the_kernels_dynamics_are_the_plain_ones_and_rotorpys():
    rotorpy = pytest.importorskip("rotorpy.vehicles.multirotor") if not os.environ.get("CI") \
        else __import__("rotorpy.vehicles.multirotor", fromlist=["Multirotor"])
    kernel = _kernel()
    from qnav_core.flight.compiled import body_of

    vehicle = load_vehicle("crazyflie")
    quad, w = Quadrotor(vehicle), vehicle.hover_rotor_speed
    rng = np.random.default_rng(0)
    commands = np.array([w + 40.0 * np.sin(0.7 * k * 0.01 + np.arange(4)) + rng.normal(0, 5, 4)
                         for k in range(300)])
    start = hover_state(vehicle, [0, 0, 1])
    ours = kernel.open_loop(body_of(kernel, quad), np.array(start), commands, 0.001, 10)
    state = start
    for command in commands:
        for _ in range(10):
            state = quad.step(state, command, 0.001)
    assert np.abs(ours[-1] - state).max() < 1e-12
    initial = {"x": np.array([0.0, 0.0, 1.0]), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]),
               "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, w)}
    peer = rotorpy.Multirotor(vehicle.rotorpy_params(), initial_state=initial,
                              control_abstraction="cmd_motor_speeds", aero=False,
                              integrator_kwargs={"method": "RK45", "rtol": 1e-10, "atol": 1e-12})
    theirs = {k: v.copy() for k, v in initial.items()}
    for command in commands:
        theirs = peer.step(theirs, {"cmd_motor_speeds": command}, 0.01)
    assert np.abs(ours[-1, 0:3] - theirs["x"]).max() < 1e-6
    assert np.abs(ours[-1, 3:6] - theirs["v"]).max() < 1e-6
    assert np.abs(ours[-1, 13:17] - theirs["rotor_speeds"]).max() < 1e-5


@pytest.mark.parametrize(("value", "mode"), [("0", "off"), ("off", "off"), ("1", "on"),
                                             ("", "auto"), ("auto", "auto")])
def test_qnav_jit_chooses(monkeypatch, value, mode):
    monkeypatch.setenv("QNAV_JIT", value)
    assert jit.mode() == mode


def test_a_short_flight_stays_plain_unless_numba_is_loaded_already():
    assert jit.pays(100_000)
    assert jit.pays(100) == ("numba" in sys.modules)


def _fly_in_child(tmp_path: Path, env: dict[str, str], mode: str = "1",
                  root: Path = ROOT) -> tuple[str, list[str]]:
    """A 40 s hover flown in a fresh Python (qnav from ``root``): its engine, whether it
    imported numba, and its notes. Nothing on stderr, exit status 0."""
    code = ("import sys\n"
            "from qnav_core.flight.simulate import simulate\n"
            "from qnav_core.trajectory.analytic import Setpoint\n"
            "log = simulate(Setpoint(position=(0, 0, 1), duration=40.0), hold_s=0.5)\n"
            "print(log.engine, 'numba' in sys.modules, *log.notes, sep='\\n')\n")
    base = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "QNAV_JIT"))}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path,
                          env={**base, "PYTHONPATH": f"{env.pop('FIRST', '')}{root}",
                               "QNAV_JIT": mode, **env})
    assert done.returncode == 0 and done.stderr == "", done.stderr
    engine, imported, *notes = done.stdout.strip().splitlines()
    return f"{engine} {'with' if imported == 'True' else 'without'} numba", notes


@pytest.mark.parametrize("failure", [
    'raise ImportError("Numba needs NumPy 2.5 or less. Got NumPy 9.9.")',
    'raise ModuleNotFoundError("No module named \'llvmlite\'", name="llvmlite")',
], ids=["another-numpy", "missing"])
def test_where_numba_cannot_load_the_twin_flies_with_one_note(tmp_path, failure):
    fake = tmp_path / "fake"
    (fake / "numba").mkdir(parents=True)
    (fake / "numba" / "__init__.py").write_text(failure + "\n")
    engine, notes = _fly_in_child(tmp_path, {"FIRST": f"{fake}{os.pathsep}"})
    assert engine == "plain without numba" and len(notes) == 1
    assert "plain simulator" in notes[0] and "numba" in notes[0]


def test_without_a_writable_cache_folder_the_twin_flies_with_one_note(tmp_path):
    _kernel()
    engine, notes = _fly_in_child(tmp_path, {"NUMBA_CACHE_DIR": "/dev/null/numba",
                                             "NUMBA_CACHE_LOCATOR_CLASSES": "UserProvidedCacheLocator"})
    assert engine.startswith("plain") and notes == [jit.plain_note(
        "no writable folder for numba's cache (set NUMBA_CACHE_DIR)")]


@pytest.mark.parametrize("where", ["beside the module", "NUMBA_CACHE_DIR"])
def test_a_cold_cache_compiles_in_the_background_once(tmp_path, where):
    """The first long flight after install flies plain (beside the module, without importing
    numba at all) and starts the compiler; the next one, once it is done, loads the kernel from
    the cache. Cold: a fresh copy of qnav_core, or a fresh NUMBA_CACHE_DIR."""
    _kernel()
    root, env, cache = ROOT, {}, tmp_path / "cache"
    if where == "beside the module":
        root = tmp_path / "src"
        shutil.copytree(ROOT / "qnav_core", root / "qnav_core",
                        ignore=shutil.ignore_patterns("__pycache__"))
        cache = root / "qnav_core" / "flight" / "__pycache__"
    else:
        env["NUMBA_CACHE_DIR"] = str(cache)
    engine, notes = _fly_in_child(tmp_path, dict(env), mode="auto", root=root)
    assert engine == ("plain without numba" if where == "beside the module"
                      else "plain with numba")
    assert notes == ["compiling the flight kernel, once, in the background (10-25 s), after this"
                     " flight, which ran on the plain simulator: the next ones run compiled"]
    locks = list(cache.rglob("qnav-flight-kernel.*.compiling"))
    assert locks
    deadline = time.monotonic() + 300
    while any(lock.exists() for lock in locks) and time.monotonic() < deadline:
        time.sleep(1.0)
    assert not list(cache.rglob("qnav-flight-kernel.*.failed"))
    assert _fly_in_child(tmp_path, dict(env), mode="auto", root=root) == ("compiled with numba", [])
