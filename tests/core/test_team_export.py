"""A team's export and bench (issue 28), checked against independent readers written here: the
Crazyswarm CSVs evaluated piece by piece with numpy against each drone's own mission.npz (the
desired states it was flown on, and the flown states), the pairs' separation by a brute-force
loop over the CSVs, crazyflies.yaml read back by PyYAML, and the bench's rows against the team's
own report.json. One small team (three Crazyflies crossing in an empty room, one of them
delayed, one taking off from the floor) is flown once for the module."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from qnav_core.cli.commands import main

ROOM = "boundary 0 0 0 4 4 2\n"
TEAM = """\
name,sx,sy,sz,gx,gy,gz,drone
a,0.5,2,1,3.5,2,1,crazyflie
b,2,0.5,1,2,3.5,1,crazyflie
c,3.5,0.5,0,0.5,3.5,1.5,crazyflie
"""
"""a and b cross the room's middle at the same height (one must wait); c takes off from the
floor and crosses above them."""
NAMES = ("a", "b", "c")
OPTIONS = ["--iterations", "100"]
"""An iteration budget: the same plans on any machine (and seed 0, the bench's first seed)."""
RATE_HZ = 500.0


@dataclass(frozen=True)
class Flown:
    map: Path
    team: Path
    dir: Path
    report: dict

    def delay(self, name: str) -> float:
        return next(d["start_delay_s"] for d in self.report["drones"] if d["name"] == name)


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> Flown:
    root = tmp_path_factory.mktemp("team_export")
    (root / "room.txt").write_text(ROOM)
    (root / "team.csv").write_text(TEAM)
    out = root / "team"
    code = main(["fly", str(root / "room.txt"), "--team", str(root / "team.csv"), "--seed", "0",
                 *OPTIONS, "--out", str(out)])
    report = json.loads((out / "report.json").read_text())
    assert code == 0, report["message"]
    assert any(d["start_delay_s"] > 0 for d in report["drones"]), "no delay to export"
    return Flown(root / "room.txt", root / "team.csv", out, report)


def run(capsys, *args) -> tuple[int, list[str]]:
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err.strip().splitlines()


def refused(capsys, out: Path, *args, needle: str) -> None:
    """One line naming the problem, exit 2, and nothing at ``out``."""
    code, lines = run(capsys, *args)
    assert code == 2
    assert len(lines) == 1 and lines[0].startswith("qnav export: error: "), lines
    assert needle in lines[0], lines[0]
    assert not out.exists()


def read_csv(path: Path) -> np.ndarray:
    with open(path, newline="") as handle:
        header, *rows = list(csv.reader(handle))
    assert header == ["Duration"] + [f"{a}^{k}" for a in ("x", "y", "z", "yaw") for k in range(8)]
    return np.array(rows, dtype=float)


def csv_positions(rows: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Each time's position from the CSV alone: find the piece, evaluate its three polynomials in
    local time (numpy's polyval, ascending powers); after the last piece, its end."""
    ends = np.cumsum(rows[:, 0])
    starts = ends - rows[:, 0]
    t = np.minimum(t, ends[-1])
    out = np.empty((len(t), 3))
    for n, when in enumerate(t):
        k = min(int(np.searchsorted(ends, when, side="right")), len(rows) - 1)
        tau = when - starts[k]
        out[n] = [np.polynomial.polynomial.polyval(tau, rows[k, 1 + 8 * a: 9 + 8 * a])
                  for a in range(3)]
    return out


def test_crazyswarm_csvs_are_the_flown_trajectories_with_their_delays(flown, tmp_path, capsys):
    out = tmp_path / "cs"
    origin = np.array([0.5, 0.25, 0.0])
    code, lines = run(capsys, "export", flown.dir, "--crazyswarm", out, "--frame-origin", *origin)
    assert code == 0, lines
    assert [line.split(":")[1].strip() for line in lines] == [
        str(out / f"{n}.csv") for n in NAMES] + [str(out / "crazyflies.yaml")]
    manifest = json.loads((out / ".qnav-manifest.json").read_text())["files"]
    assert sorted(manifest) == sorted([f"{n}.csv" for n in NAMES] + ["crazyflies.yaml"])
    team = {row[0]: np.array(row[1:7], dtype=float)
            for row in csv.reader(TEAM.splitlines()[1:])}
    t_all = None
    for name in NAMES:
        rows = read_csv(out / f"{name}.csv")
        with np.load(flown.dir / name / "mission.npz") as arrays:
            t_des, pos_des, t, pos = (arrays[k] for k in ("t_des", "pos_des", "t", "pos"))
        drone = json.loads((flown.dir / name / "report.json").read_text())
        assert rows[:, 0].sum() == pytest.approx(t_des[-1], abs=1e-9)
        np.testing.assert_allclose(csv_positions(rows, t_des) + origin, pos_des, atol=1e-9)
        during = t <= t_des[-1]
        error = np.linalg.norm(csv_positions(rows, t[during]) + origin - pos[during], axis=1)
        assert error.max() <= drone["tracking_max_m"] + 1e-9
        np.testing.assert_allclose(rows[0, [1, 9, 17]] + origin, team[name][:3], atol=1e-12)
        delay = flown.delay(name)
        first_still = not rows[0, [*range(2, 9), *range(10, 17), *range(18, 25)]].any()
        assert first_still == (delay > 0), name  # the delay is a hold piece, only where there is one
        if delay > 0:
            assert rows[0, 0] == pytest.approx(delay, abs=1e-12)
        t_all = t_des if t_all is None or len(t_des) > len(t_all) else t_all
    # Every pair kept apart on the CSVs alone, each holding at its goal once it ends.
    sep = flown.report["separation"]
    clock = np.arange(int(math.ceil(t_all[-1] * RATE_HZ)) + 1) / RATE_HZ
    at = {n: csv_positions(read_csv(out / f"{n}.csv"), clock) for n in NAMES}
    best = math.inf
    for i, first in enumerate(NAMES):
        for second in NAMES[i + 1:]:
            d = at[first] - at[second]
            best = min(best, float(np.sqrt((d[:, 0]**2 + d[:, 1]**2) / sep["rx_m"]**2
                                           + d[:, 2]**2 / sep["rz_m"]**2).min()))
    assert best >= 1.0


def test_crazyflies_yaml_is_crazyswarm2s_form(flown, tmp_path, capsys):
    yaml = pytest.importorskip("yaml")
    out = tmp_path / "cs"
    origin = np.array([0.5, 0.25, 0.0])
    assert run(capsys, "export", flown.dir, "--crazyswarm", out, "--frame-origin", *origin)[0] == 0
    text = (out / "crazyflies.yaml").read_text()
    swarm = yaml.safe_load(text)
    assert swarm["fileversion"] == 3
    assert list(swarm["robots"]) == list(NAMES)
    team = list(csv.reader(TEAM.splitlines()[1:]))
    for number, (name, *numbers, _) in enumerate(team, start=1):
        robot = swarm["robots"][name]
        assert robot["enabled"] is True
        assert robot["uri"] == f"radio://0/80/2M/E7E7E7E7{number:02X}"
        start = np.array(numbers[:3], dtype=float)
        standing = np.array([start[0], start[1], 0.0]) - origin  # the empty room's floor
        assert robot["initial_position"] == pytest.approx(standing.tolist(), abs=1e-12)
        assert robot["type"] in swarm["robot_types"]
    kind = swarm["robot_types"][swarm["robots"]["a"]["type"]]
    assert kind["motion_capture"]["tracking"] == "librigidbodytracker"
    assert swarm["all"]["firmware_params"]["commander"]["enHighLevel"] == 1
    uri_lines = [line for line in text.splitlines() if line.strip().startswith("uri:")]
    assert len(uri_lines) == 3 and all("# EDIT" in line for line in uri_lines)
    assert "starts where it stands" in text.split("  c:")[1].splitlines()[0]  # c's floor start


def test_tello_scripts_wait_their_start_delay(flown, tmp_path, capsys):
    """A delayed drone's script waits after take-off (``delay S``, DJI's sender's pause); a
    Crazyflie team is no Tello team."""
    for name in NAMES:
        path = tmp_path / f"{name}.txt"
        assert run(capsys, "export", flown.dir / name, "--tello", path)[0] == 0
        commands = [line for line in path.read_text().splitlines() if not line.startswith("#")]
        delay = flown.delay(name)
        assert commands[:2] == ["command", "takeoff"]
        if delay > 0:
            assert commands[2] == f"delay {delay:g}"
            assert all(not c.startswith("delay") for c in commands[3:])
        else:
            assert not any(c.startswith("delay") for c in commands)
    refused(capsys, tmp_path / "tl", "export", flown.dir, "--tello", tmp_path / "tl",
            needle="a is a crazyflie (its report's drone), not a Tello")


def edit(folder: Path, file: str, change) -> None:
    path = folder / file
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize("file, change, needle", [
    ("report.json", lambda r: r.update(status="collision"), "the team ended in collision"),
    ("report.json", lambda r: r["drones"][1].update(name="../b"), "'../b' is not a drone's name"),
    ("report.json", lambda r: r["drones"][0].update(start_delay_s=1.0),
     "a's start delay is 1 s, but its trajectory"),
    ("report.json", lambda r: r.update(separation={"rx_m": 3.0, "ry_m": 3.0, "rz_m": 3.0}),
     "come within the separation ellipsoid"),
    ("a/report.json", lambda r: r.update(drone="tello"), "a is a tello"),
    ("b/report.json", lambda r: r.update(status="timeout"), "b: the mission ended in timeout"),
])
def test_a_failed_or_altered_team_writes_nothing(flown, tmp_path, capsys, file, change, needle):
    team = tmp_path / "team"
    shutil.copytree(flown.dir, team)
    edit(team, file, change)
    refused(capsys, tmp_path / "cs", "export", team, "--crazyswarm", tmp_path / "cs",
            needle=needle)


def test_an_outdir_is_replaced_only_with_force_and_never_a_users_file(flown, tmp_path, capsys):
    out = tmp_path / "cs"
    assert run(capsys, "export", flown.dir, "--crazyswarm", out)[0] == 0
    before = (out / "a.csv").read_bytes()
    code, lines = run(capsys, "export", flown.dir, "--crazyswarm", out)
    assert code == 2 and "exists and is not empty; pass --force" in lines[0]
    assert run(capsys, "export", flown.dir, "--crazyswarm", out, "--force")[0] == 0
    assert (out / "a.csv").read_bytes() == before
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "b.csv").write_text("my own trajectory\n")
    code, lines = run(capsys, "export", flown.dir, "--crazyswarm", mine, "--force")
    assert code == 2 and "b.csv was not written by qnav" in lines[0]
    assert (mine / "b.csv").read_text() == "my own trajectory\n"
    assert sorted(p.name for p in mine.iterdir()) == ["b.csv"]


@pytest.mark.parametrize("source, flags, needle", [
    ("", ["--crazyflie", "x.csv"], "is a team folder: --crazyflie writes one mission's file"),
    ("a", ["--crazyswarm", "OUT"], "--crazyswarm OUTDIR takes a team folder"),
    ("", ["--crazyswarm", "OUT", "--refit"], "--refit is not offered for a team"),
    ("", ["--crazyswarm", "TEAM"], "the team folder (or a drone's) itself"),
])
def test_flags_that_do_not_fit_the_source_are_one_line(flown, tmp_path, capsys, source, flags,
                                                        needle):
    paths = {"OUT": str(tmp_path / "out"), "TEAM": str(flown.dir), "x.csv": str(tmp_path / "x.csv")}
    code, lines = run(capsys, "export", flown.dir / source, *(paths.get(f, f) for f in flags))
    assert code == 2 and len(lines) == 1 and needle in lines[0], lines
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.csv").exists()


def read_rows(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def check_row(row: dict, flown: Flown) -> None:
    """A bench row against the team's report.json (the same seed and options)."""
    report = flown.report
    assert (row["map"], row["team"], row["seed"]) == (str(flown.map), str(flown.team), "0")
    assert row["status"] == report["status"] == "success"
    assert int(row["drones"]) == len(NAMES)
    assert int(row["successes"]) == sum(d["status"] == "success" for d in report["drones"])
    assert row["closest_pair"].split() == report["closest_pair"]["drones"]
    assert float(row["closest_d"]) == pytest.approx(report["closest_pair"]["d"], rel=1e-6)
    assert float(row["min_planned_d"]) == pytest.approx(report["min_planned_d"], rel=1e-12)
    assert float(row["wall_time_s"]) >= float(row["planning_time_s"]) > 0.0
    walls = dict(cell.split("=") for cell in row["drone_wall_s"].split())
    assert list(walls) == list(NAMES) and all(float(v) > 0.0 for v in walls.values())


def test_bench_team_rows_are_the_teams_reports_and_resume(flown, tmp_path, capsys):
    out = tmp_path / "bench.csv"
    command = ["bench", flown.map, "--team", flown.team, "--seeds", "1", *OPTIONS, "--jobs", "1",
               "--out", out]
    assert main([str(a) for a in command]) == 0
    rows = read_rows(out)
    assert len(rows) == 1
    check_row(rows[0], flown)
    summary = capsys.readouterr().out
    assert "1/1" in summary and "3/3" in summary
    before = out.read_bytes()
    assert main([str(a) for a in command + ["--resume"]]) == 0
    assert "nothing to run: all 1 missions are already in" in capsys.readouterr().out
    assert out.read_bytes() == before


def test_bench_team_rows_on_a_dask_cluster(flown, tmp_path, capsys):
    """The same team on a real local Dask cluster (Dask's own commands, as tests/core/
    test_cluster.py starts it): the files travel as bytes, the row comes back the same."""
    from dask_cluster import local_cluster

    (tmp_path / "workers").mkdir()
    out = tmp_path / "cluster.csv"
    with local_cluster(workers=1, cwd=tmp_path / "workers") as cluster:
        code = main([str(a) for a in ["bench", flown.map, "--team", flown.team, "--seeds", "1",
                                      *OPTIONS, "--scheduler", cluster.address, "--out", out]])
    assert code == 0, capsys.readouterr().err
    rows = read_rows(out)
    assert len(rows) == 1
    check_row(rows[0], flown)


def test_swarm_names_are_ros_names_and_stay_strings_in_yaml():
    """Crazyswarm2 names ROS 2 topics after its robots: 'cf-1' is refused; a name YAML 1.1 would
    read as a boolean ('on', 'No') is quoted, so that it comes back a string."""
    yaml = pytest.importorskip("yaml")
    from qnav_core.base.errors import ExportError
    from qnav_core.export.swarm import SwarmRobot, check_robot_name, crazyflies_yaml

    for name in ("cf-1", "1cf", "cf.1"):
        with pytest.raises(ExportError, match=f"drone '{re.escape(name)}': Crazyswarm2 names"):
            check_robot_name(name, "team")
    robots = [SwarmRobot(name, k + 1, np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.0)
              for k, name in enumerate(("on", "No", "cf_3"))]
    swarm = yaml.safe_load(crazyflies_yaml(robots, "team", ["on.csv", "No.csv", "cf_3.csv"]))
    assert list(swarm["robots"]) == ["on", "No", "cf_3"]
    assert swarm["robots"]["cf_3"]["uri"] == "radio://0/80/2M/E7E7E7E703"
