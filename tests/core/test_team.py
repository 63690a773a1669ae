"""A team of drones (issue 28): the team file's errors, the separation against a brute-force
double loop, and four drones swapping diagonal corners around a central cube, checked on the
flown states by an independent pair check."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from qnav_core.base.errors import OptionsError, TeamError
from qnav_core.team.roster import check_roster, parse_roster, read_roster
from qnav_core.team.separation import Separation, closest_pair, common_clock
from qnav_core.vehicles import load_vehicle
from qnav_core.world.maps import parse_text

SWAP_MAP = """\
boundary 0 0 0 6 6 3
block 2.5 2.5 0 3.5 3.5 3 120 120 120
"""
"""A 6 x 6 x 3 m room with one cube-like pillar in the middle, floor to ceiling."""

SWAP_TEAM = """\
name,sx,sy,sz,gx,gy,gz
a,1,1,1.5,5,5,1.5
b,5,5,1.5,1,1,1.5
c,1,5,1.5,5,1,1.5
d,5,1,1.5,1,5,1.5
"""
"""Four drones at the corners, each flying to the opposite one: every path crosses the pillar's
neighbourhood, where the four meet."""

HEADER = "name,sx,sy,sz,gx,gy,gz"


def swap_map():
    return parse_text(SWAP_MAP, "swap.txt")


def one_line_error(text: str, line: int, *words: str, drone: str = "tello"):
    with pytest.raises(TeamError) as info:
        check_roster(parse_roster(text, "team.csv", drone), swap_map(),
                     Separation.default([load_vehicle(drone)]))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"team.csv:{line}: "), message
    for word in words:
        assert word in message, message
    return message


@pytest.mark.parametrize("text, line, words", [
    (f"{HEADER}\na,1,1,1,5,5,1\na,2,2,1,4,4,1\n", 3, ("duplicate name", "'a'", "line 2")),
    (f"{HEADER}\na,1,1,1,5,5\n", 2, ("missing field gz",)),
    (f"{HEADER}\na,1,1,1,5,5,\n", 2, ("missing field gz",)),
    (f"{HEADER}\na,1,x,1,5,5,1\n", 2, ("sy", "'x' is not a number")),
    (f"{HEADER}\na,1,1,nan,5,5,1\n", 2, ("sz", "not a finite number")),
    (f"{HEADER},drone\na,1,1,1,5,5,1,mavic\n", 2, ("unknown drone", "'mavic'", "crazyflie")),
    ("name,sx,sy,sz,gx,gy\n", 1, ("missing column gz",)),
    (f"{HEADER}\n../x,1,1,1,5,5,1\n", 2, ("name '../x'", "names the drone's folder")),
    (f"{HEADER}\na,3,3,1,5,5,1\n", 2, ("a: start (3, 3, 1) is inside block 0",)),
    (f"{HEADER}\na,1,1,1,9,5,1\n", 2, ("a: goal (9, 5, 1)", "outside the boundary")),
    (f"{HEADER}\na,1,1,1,5,5,1\nb,1.1,1,1,4,4,1\n", 3,
     ("starts of a (line 2) and b", "closer than the separation")),
    (f"{HEADER}\na,1,1,1,5,5,1\n\nb,2,2,1,5,5,1.3\n", 4,
     ("goals of a (line 2) and b", "normalised distance 0.706")),
])
def test_roster_errors_name_file_and_line(text, line, words):
    one_line_error(text, line, *words)


def test_roster_reads_drones_and_default(tmp_path):
    path = tmp_path / "team.csv"
    path.write_text(f"{HEADER},drone\na,1,1,1,5,5,1,crazyflie\nb,5,5,1,1,1,1,\n")
    roster = read_roster(path, "tello")
    assert roster.names == ("a", "b")
    assert [m.drone for m in roster.members] == ["crazyflie", "tello"]
    assert [m.line for m in roster.members] == [2, 3]
    np.testing.assert_array_equal(roster.members[1].goal, [1, 1, 1])
    team = check_roster(roster, swap_map(), Separation.default(roster.vehicles()))
    assert [m.ends[0].kind for m in team] == ["free", "free"]


def test_default_separation_arithmetic():
    # Crazyflie: half-size 0.065 m (vehicles.toml): rx = 2 x 0.065 + 0.03 = 0.16, rz = 2.5 rx.
    cf = Separation.default([load_vehicle("crazyflie")])
    assert cf.rx == pytest.approx(0.16) and cf.rz == pytest.approx(0.40)
    # A mixed team takes the larger body: the Tello's 0.07 m gives 0.17 and 0.425 m.
    mixed = Separation.default([load_vehicle("crazyflie"), load_vehicle("tello")])
    assert mixed.rx == pytest.approx(0.17) and mixed.rz == pytest.approx(0.425)


def test_separation_refused_below_the_bodies():
    cf = [load_vehicle("crazyflie")]
    assert Separation.of(0.13, 0.30, cf).rx == 0.13  # two bodies at any yaw: 2 x 0.065 m
    # The Crazyswarm's 0.12 m is below qnav's Crazyflie half-size (the footprint's
    # circumscribed radius, any yaw): refused, as two bodies could touch.
    with pytest.raises(OptionsError, match=re.escape("rx 0.12 m is below the bodies' size, 0.13")):
        Separation.of(0.12, 0.30, cf)
    with pytest.raises(OptionsError, match="rz 0.02 m"):
        Separation.of(0.13, 0.02, cf)


def brute_closest(t, pos, rx, rz):
    """A double loop over pairs and samples, in plain floats."""
    best = (math.inf, None, None, None)
    for n in range(len(t)):
        for i in range(pos.shape[1]):
            for j in range(i + 1, pos.shape[1]):
                dx, dy, dz = (float(a - b) for a, b in zip(pos[n, i], pos[n, j]))
                d = math.sqrt((dx * dx + dy * dy) / rx**2 + dz * dz / rz**2)
                if d < best[0]:
                    best = (d, i, j, float(t[n]))
    return best


@pytest.mark.parametrize("seed", range(5))
def test_closest_pair_matches_brute_force(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    k, n = 2 + seed, 60
    t = np.arange(n) * 0.002
    pos = rng.uniform(0.0, 2.0, (n, k, 3))
    sep = Separation(0.16, 0.40)
    monkeypatch.setattr("qnav_core.team.separation.PAIR_CHUNK", 7)  # several chunks
    found = closest_pair(t, pos, sep)
    d, i, j, when = brute_closest(t, pos, 0.16, 0.40)
    assert (found.first, found.second, found.t) == (i, j, when)
    assert found.d == pytest.approx(d, rel=1e-12)


def test_common_clock_holds_the_last_state():
    t_long = np.arange(5) * 0.1
    t, pos = common_clock([t_long[:2], t_long], [np.ones((2, 3)), np.zeros((5, 3))])
    np.testing.assert_array_equal(t, t_long)
    np.testing.assert_array_equal(pos[:, 0], np.ones((5, 3)))
    assert closest_pair(t, pos, Separation(1.0, 1.0)).d == pytest.approx(math.sqrt(3))


SWAP_OPTIONS = dict(seed=4, time_budget=None, iterations=1500, drone="crazyflie")
"""An iteration budget and a seed: the same plans on any machine (seed 4: two of the drones
wait 0.5 s; seeds 0-3 find paths round opposite sides of the pillar that need no delay)."""


@pytest.fixture(scope="module")
def swap(tmp_path_factory):
    from qnav_core.mission.options import MissionOptions
    from qnav_core.team.run import run_team

    path = tmp_path_factory.mktemp("team") / "team.csv"
    path.write_text(SWAP_TEAM)
    return run_team(swap_map(), path, MissionOptions.of(**SWAP_OPTIONS))


def test_four_drones_swap_corners_around_the_cube(swap):
    report = swap.report
    assert report.status == "success", report.message
    assert report.separation == {"rx_m": pytest.approx(0.16), "ry_m": pytest.approx(0.16),
                                 "rz_m": pytest.approx(0.40)}
    roster = parse_roster(SWAP_TEAM, "team.csv", "crazyflie")
    for member in roster.members:
        mission = swap.missions[member.name]
        assert mission.status == "success", (member.name, mission.report.message)
        assert np.linalg.norm(mission.flight.pos[-1] - member.goal) < 0.1
        assert not mission.report.collision
    assert [row["name"] for row in report.drones] == ["a", "b", "c", "d"]


def test_swap_flown_states_keep_the_ellipsoid_by_brute_force(swap):
    """Every pair at every simulation step, each drone held at its last state after its flight
    ended: a plain loop over the flights' own arrays, not the team's common clock."""
    flights = [swap.missions[name].flight for name in ("a", "b", "c", "d")]
    rates = {round(1.0 / float(f.t[1] - f.t[0])) for f in flights}
    assert rates == {500}  # the simulation's rate: every step checked
    n = max(len(f.t) for f in flights)
    rx, rz = 0.16, 0.40
    best = math.inf
    for step in range(n):
        at = [f.pos[min(step, len(f.pos) - 1)] for f in flights]
        for i in range(4):
            for j in range(i + 1, 4):
                dx, dy, dz = at[i] - at[j]
                best = min(best, math.sqrt((dx * dx + dy * dy) / rx**2 + dz * dz / rz**2))
    assert best >= 1.0
    assert swap.report.closest_pair["d"] == pytest.approx(best, rel=1e-9)


def test_swap_delays_are_on_the_grid_and_hovered(swap):
    from qnav_core.team.plan import DELAY_STEP_S

    for drone in swap.plan.drones:
        assert drone.delay_s / DELAY_STEP_S == pytest.approx(round(drone.delay_s / DELAY_STEP_S))
        flown = swap.missions[drone.name].trajectory
        assert flown.duration == pytest.approx(drone.delay_s + drone.trajectory.duration)
        before = flown.evaluate(np.linspace(0.0, drone.delay_s, 5)).pos
        np.testing.assert_allclose(before, np.tile(drone.member.member.start, (5, 1)),
                                   atol=1e-12)
    assert swap.plan.min_planned_d >= swap.plan.factor
    # A drone's own flight time starts when it sets off; the team's ends with the last landing.
    holds = []
    for row in swap.report.drones:
        flight = swap.missions[row["name"]].flight
        moved = np.flatnonzero(np.linalg.norm(flight.pos - flight.pos[0], axis=1) > 1e-3)[0]
        assert flight.t[moved] >= row["start_delay_s"]  # it hovered through its delay
        assert row["flight_time_s"] == pytest.approx(flight.hold_start_s - row["start_delay_s"])
        holds.append(flight.hold_start_s)
    assert swap.report.team_time_s == pytest.approx(max(holds))
    assert any(row["start_delay_s"] > 0 for row in swap.report.drones)


def test_no_joint_plan_names_the_drones(tmp_path):
    """Two drones swapping ends in a tube too narrow to pass: exit 3, both named."""
    from qnav_core.mission.options import MissionOptions
    from qnav_core.team.plan import TeamPlanOptions
    from qnav_core.team.run import run_team

    tube = parse_text("boundary 0 0 0 4 0.7 0.7\n", "tube.txt")
    path = tmp_path / "team.csv"
    path.write_text(f"{HEADER}\na,0.5,0.35,0.35,3.5,0.35,0.35\nb,3.5,0.35,0.35,0.5,0.35,0.35\n")
    outcome = run_team(tube, path, MissionOptions.of(**SWAP_OPTIONS),
                       team_options=TeamPlanOptions(max_delay_s=5.0, replan_rounds=1))
    assert outcome.report.status == "no_path", outcome.report.message
    assert outcome.report.exit_code == 3
    assert sorted(outcome.report.unseparated) == ["a", "b"]
    assert "a" in outcome.report.message and "b" in outcome.report.message


def test_team_folder_files_keep_the_ellipsoid_by_brute_force(swap, tmp_path):
    """The written files, read back with plain numpy: one mission folder per drone, one
    manifest for the team, and no pair inside the ellipsoid on the flown states."""
    import json

    from qnav_core.base.outputs import OutputFolder
    from qnav_core.team.folder import team_outputs, write_team_outputs

    out = tmp_path / "swap"
    with OutputFolder(out, team_outputs(swap.missions)) as folder:
        write_team_outputs(swap, folder)
        folder.finish()
    manifest = json.loads((out / ".qnav-manifest.json").read_text())["files"]
    from qnav_core.team.plots import TEAM_PLOTS

    assert sorted(manifest) == sorted(["report.json", *TEAM_PLOTS] + [
        f"{n}/{f}" for n in "abcd" for f in ("mission.npz", "report.json")])
    team = json.loads((out / "report.json").read_text())
    assert team["status"] == "success"
    flown = []
    for name in "abcd":
        assert json.loads((out / name / "report.json").read_text())["status"] == "success"
        with np.load(out / name / "mission.npz") as arrays:
            flown.append((arrays["t"], arrays["pos"], arrays["goal"]))
    n = max(len(t) for t, _, _ in flown)
    best = math.inf
    for step in range(n):
        at = [pos[min(step, len(pos) - 1)] for _, pos, _ in flown]
        for i in range(4):
            for j in range(i + 1, 4):
                dx, dy, dz = at[i] - at[j]
                best = min(best, math.sqrt((dx * dx + dy * dy) / 0.16**2 + dz * dz / 0.40**2))
    assert best >= 1.0
    assert team["closest_pair"]["d"] == pytest.approx(best, rel=1e-9)
    # The separation plot's curves: each drone's nearest teammate, their lowest the closest pair.
    from qnav_core.team.plots import nearest_teammate

    nearest = nearest_teammate(swap.t, swap.pos, swap.plan.separation)
    assert nearest.shape == (len(swap.t), 4)
    assert nearest.min() == pytest.approx(best, rel=1e-9)
    assert all((out / name).stat().st_size > 10_000 for name in TEAM_PLOTS)
    for _, pos, goal in flown:
        assert np.linalg.norm(pos[-1] - goal) < 0.1


def test_cli_team_errors_are_one_line(tmp_path, capsys):
    from qnav_core.cli.commands import main

    (tmp_path / "swap.txt").write_text(SWAP_MAP)
    (tmp_path / "team.csv").write_text(f"{HEADER}\na,1,1,1,5,5,1\na,5,5,1,1,1,1\n")
    code = main(["fly", str(tmp_path / "swap.txt"), "--team", str(tmp_path / "team.csv"),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err == (f"qnav fly: error: {tmp_path / 'team.csv'}:3: duplicate name 'a' (first on"
                   " line 2)")
    assert not (tmp_path / "out").exists()


def test_plan_team_writes_delays_and_trajectories_that_keep_the_planning_factor(tmp_path,
                                                                                capsys):
    """``qnav plan --team``: the file's trajectories, evaluated here with plain numpy (each
    drone at its start before its delay, at its goal after its end), keep every pair at
    d >= the planning factor at 200 Hz (the planner checks at 100 Hz)."""
    import json

    from qnav_core.cli.commands import main

    (tmp_path / "swap.txt").write_text(SWAP_MAP)
    (tmp_path / "team.csv").write_text(SWAP_TEAM)
    out = tmp_path / "plan.json"
    code = main(["plan", str(tmp_path / "swap.txt"), "--team", str(tmp_path / "team.csv"),
                 "--drone", "crazyflie", "--iterations", "1500", "--seed", "4", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    record = json.loads(out.read_text())
    assert record["status"] == "success" and sorted(record["order"]) == list("abcd")
    drones = record["drones"]
    assert [d["name"] for d in drones] == list("abcd")

    def position(drone, t):
        knots = np.array(drone["trajectory"]["knots"])
        coeffs = np.array(drone["trajectory"]["coeffs"])
        local = np.clip(t - drone["start_delay_s"], 0.0, knots[-1])
        seg = np.minimum(np.searchsorted(knots, local, side="right") - 1, len(coeffs) - 1)
        tau = local - knots[seg]
        powers = tau[:, None] ** np.arange(8)
        return np.einsum("nak,nk->na", coeffs[seg], powers)

    end = max(d["start_delay_s"] + d["trajectory_duration_s"] for d in drones)
    t = np.linspace(0.0, end, int(end * 200) + 1)
    at = [position(d, t) for d in drones]
    roster = parse_roster(SWAP_TEAM, "team.csv", "crazyflie")
    for member, pos in zip(roster.members, at):
        np.testing.assert_allclose(pos[0], member.start, atol=1e-9)
        np.testing.assert_allclose(pos[-1], member.goal, atol=1e-6)
    best = min(float(np.sqrt(((at[i][:, :2] - at[j][:, :2]) ** 2).sum(1) / 0.16**2
                             + (at[i][:, 2] - at[j][:, 2]) ** 2 / 0.40**2).min())
               for i in range(4) for j in range(i + 1, 4))
    assert best >= record["planning_factor"] - 1e-3
    assert record["min_planned_d"] == pytest.approx(best, abs=0.02)


def test_a_spent_team_budget_is_exit_3_naming_the_drones_not_planned(tmp_path, capsys):
    from qnav_core.cli.commands import main

    (tmp_path / "swap.txt").write_text(SWAP_MAP)
    (tmp_path / "team.csv").write_text(SWAP_TEAM)
    code = main(["plan", str(tmp_path / "swap.txt"), "--team", str(tmp_path / "team.csv"),
                 "--team-budget", "1e-9", "--iterations", "200", "--out",
                 str(tmp_path / "plan.json")])
    err = capsys.readouterr().err
    assert code == 3
    assert "planning budget of 1e-09 s ran out with a, b, c, d not yet planned" in err
    record = json.loads((tmp_path / "plan.json").read_text())
    assert record["status"] == "no_path" and record["unseparated"] == list("abcd")


def test_team_folder_subfolders_are_owned_like_files(tmp_path):
    """A drone's folder is made by its first write, removed with its files by a run that does
    not finish, and a file there that qnav did not write is refused even with --force."""
    from qnav_core.base.outputs import OutputError, OutputFolder

    out = tmp_path / "team"
    names = ["report.json", "a/report.json"]
    with OutputFolder(out, names) as folder:
        folder.write_text("a/report.json", "{}")
        assert (out / "a" / "report.json").is_file()
    assert not out.exists()  # not finished: nothing left, the subfolder included
    (out / "a").mkdir(parents=True)
    (out / "a" / "report.json").write_text("mine")
    with pytest.raises(OutputError, match="a/report.json was not written by qnav"):
        OutputFolder(out, names, force=True).open()
    assert (out / "a" / "report.json").read_text() == "mine"


def test_a_forced_rerun_with_other_drones_removes_the_old_drones_folders(tmp_path):
    """``--force`` replaces the last run's outputs, all of them: a team re-run with other names
    leaves no folder of a drone it no longer has (which a viewer would take for this run's),
    keeps a file of the user's there, and never follows a manifest entry out of the folder."""
    import json

    from qnav_core.base.outputs import MANIFEST, OutputFolder

    out = tmp_path / "team"
    with OutputFolder(out, ["report.json", "a/report.json", "b/report.json"]) as folder:
        for name in ("a/report.json", "b/report.json", "report.json"):
            folder.write_text(name, "{}")
        folder.finish()
    (out / "b" / "notes.txt").write_text("mine")
    outside = tmp_path / "outside.txt"
    outside.write_text("{}")
    manifest = json.loads((out / MANIFEST).read_text())
    manifest["files"]["../outside.txt"] = manifest["files"]["report.json"]  # same bytes
    (out / MANIFEST).write_text(json.dumps(manifest))
    with OutputFolder(out, ["report.json", "c/report.json"], force=True) as folder:
        folder.write_text("c/report.json", "{}")
        folder.write_text("report.json", "{}")
        folder.finish()
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()) == [
        MANIFEST, "b/notes.txt", "c/report.json", "report.json"]
    assert not (out / "a").exists() and outside.read_text() == "{}"


def test_check_team_says_per_drone_what_the_single_check_says(tmp_path, capsys):
    """``qnav check MAP --team``: a header, then each drone's start and goal lines as the
    single-drone ``qnav check --start --goal`` prints them for that drone (floor starts too)."""
    from qnav_core.cli.commands import main

    (tmp_path / "swap.txt").write_text(SWAP_MAP)
    team = f"{HEADER},drone\na,1,1,0,5,5,1.5,crazyflie\nb,5,5,1.5,1,1,0,tello\n"
    (tmp_path / "team.csv").write_text(team)
    assert main(["check", str(tmp_path / "swap.txt"), "--team", str(tmp_path / "team.csv")]) == 0
    header, *drones = capsys.readouterr().out.strip().splitlines()
    assert "2 drones" in header and "rx = ry = 0.17 m, rz = 0.425 m" in header  # a Tello's
    assert len(drones) == 2
    for line, row in zip(drones, team.splitlines()[1:]):
        name, *numbers, drone = row.split(",")
        assert main(["check", str(tmp_path / "swap.txt"), "--drone", drone,
                     "--start", *numbers[:3], "--goal", *numbers[3:]]) == 0
        single = capsys.readouterr().out.strip().splitlines()
        start_note, goal_note = single[1], single[2]
        assert line.startswith(f"{name} ({drone}, margin ")
        assert line.endswith(f": {start_note}; {goal_note}")
