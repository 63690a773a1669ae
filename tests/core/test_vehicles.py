"""vehicles.toml is the one file of a drone: every value is checked as it is loaded, with one line
naming the file, the drone and the key; the mission's trajectory and the controller follow the
drone's limits."""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from qnav_core.flight.control import CascadedPID
from qnav_core.mission import run as mission_run
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.trajectory import Limits
from qnav_core.vehicles import DATA_FILE, VehicleError, load_vehicle
from qnav_core.world.maps import parse_text

SHIPPED = DATA_FILE.read_text()


def tello_table() -> str:
    """The shipped Tello's tables (its own and its limits), as text to break."""
    start = SHIPPED.index("[tello]")
    return SHIPPED[start:]


def load_broken(tmp_path, text: str):
    path = tmp_path / "vehicles.toml"
    path.write_text(text)
    return load_vehicle("tello", path)


def test_the_shipped_drones_load():
    for key in ("tello", "crazyflie"):
        vehicle = load_vehicle(key)
        assert vehicle.limits.trajectory_thrust_accel_max > 9.81
        assert vehicle.limits.command_tilt_max_deg > vehicle.limits.trajectory_tilt_max_deg


@pytest.mark.parametrize(("old", "new", "message"), [
    ("mass = 0.080 ", "mass = -0.080 ", r"\[tello\] mass: -0\.08 must be > 0"),
    ("mass = 0.080 ", "mass = true ", r"\[tello\] mass: True is not a number"),
    ("mass = 0.080 ", "mass = nan ", r"\[tello\] mass: nan is not finite"),
    ("mass = 0.080 ", "masse = 0.080 ", r"\[tello\]: missing mass"),
    ("drag = [0.0, 0.0, 0.0]", "drag = [0.0, 0.0, 0.0]\nbattery = 1.1", r"\[tello\]: unknown key battery"),
    ("inertia = [6.83e-5, 7.52e-5, 1.21e-4]", "inertia = [6.83e-5, 7.52e-5]",
     r"\[tello\] inertia: expected shape \(3,\), got shape \(2,\)"),
    ("rotor_directions = [1, -1, 1, -1]", "rotor_directions = [1, -1, 2, -1]",
     r"\[tello\] rotor_directions: .*each rotor turns \+1 or -1"),
    ("rotor_speed_max = 3000.0", "rotor_speed_max = 0.0", r"\[tello\] rotor_speed_max: 0 must be > 0"),
    ("trajectory_thrust_accel_max = 13.0", "trajectory_thrust_accel_max = 9.0",
     r"\[tello\.limits\] trajectory_thrust_accel_max: 9 must be > g, or it cannot hover"),
    ("command_tilt_max_deg = 40.0", "command_tilt_max_deg = 95.0",
     r"\[tello\.limits\] command_tilt_max_deg: 95 must be below 90 degrees"),
    ("command_rate_max = 10.0", "command_rates_max = 10.0", r"\[tello\.limits\]: missing command_rate_max"),
])
def test_a_broken_value_is_one_line_naming_the_drone_and_key(tmp_path, old, new, message):
    text = tello_table()
    assert old in text
    with pytest.raises(VehicleError, match=r"^vehicles\.toml: " + message) as caught:
        load_broken(tmp_path, text.replace(old, new, 1))
    assert "\n" not in str(caught.value)


def test_a_file_that_is_not_toml_is_one_line(tmp_path):
    with pytest.raises(VehicleError, match=r"^vehicles\.toml: .*line 1"):
        load_broken(tmp_path, "[tello\nmass = 1\n")


def test_the_cli_says_a_broken_vehicle_in_one_line(tmp_path):
    """A broken file reached through the command line (here: the drone's table as the only
    drone of a copied package data file) is one line and exit 2, no traceback."""
    script = ("import sys, qnav_core.vehicles as v, pathlib;"
              f"broken = pathlib.Path({str(tmp_path)!r}) / 'vehicles.toml';"
              "broken.write_text(v.DATA_FILE.read_text().replace('mass = 0.080 ', 'mass = 0 ', 1));"
              "v.DATA_FILE = broken; v.load_vehicle.__defaults__ = ('tello', broken);"
              "v.vehicle_names.__defaults__ = (broken,);"
              "from qnav_core.cli import main; sys.exit(main(['check']))")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert re.fullmatch(r"qnav: error: vehicles\.toml: \[tello\] mass: 0 must be > 0\n",
                        done.stderr), done.stderr


def max_tilt_deg(trajectory) -> float:
    """The largest angle between a + g and world z along a trajectory, densely sampled."""
    acc = trajectory.evaluate(np.linspace(0, trajectory.duration, 4000)).acc + [0.0, 0.0, 9.81]
    return float(np.degrees(np.arccos(acc[:, 2] / np.linalg.norm(acc, axis=1))).max())


def test_the_mission_plans_for_the_drones_own_limits(monkeypatch):
    """The same mission for the shipped Tello and for a Tello whose file lets its trajectory
    tilt only 8 degrees: the second stays within 8 degrees and takes longer."""
    open_map = parse_text("boundary 0 0 0 12 4 4\nstart 1 2 2\ngoal 11 2 2\n")
    options = MissionOptions.of(time_budget=None, iterations=200, v_max=5.0, a_max=10.0)
    shipped = run_mission(open_map, options)
    vehicle = load_vehicle()
    gentle = replace(vehicle, limits=replace(vehicle.limits, trajectory_tilt_max_deg=8.0))
    monkeypatch.setattr(mission_run, "load_vehicle", lambda key: gentle)
    careful = run_mission(open_map, options)
    assert shipped.report.ok and careful.report.ok, careful.report.message
    assert 8.5 < max_tilt_deg(shipped.trajectory) <= 35.0 + 0.5
    assert max_tilt_deg(careful.trajectory) <= 8.0 + 0.1
    assert careful.trajectory.duration > shipped.trajectory.duration
    assert Limits().for_vehicle(gentle).tilt_max_deg == 8.0


def test_the_controller_caps_follow_the_drone():
    vehicle = load_vehicle("crazyflie")
    tight = replace(vehicle, limits=replace(vehicle.limits, command_accel_max=1.0))
    pid = CascadedPID(tight)
    capped = pid._limit_acceleration([5.0, 0.0, 0.0])
    assert np.linalg.norm(capped) == pytest.approx(1.0)
    free = CascadedPID(vehicle)._limit_acceleration([5.0, 0.0, 0.0])
    assert np.linalg.norm(free) == pytest.approx(5.0)
