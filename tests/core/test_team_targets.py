"""Issue 28's targets that the swap test (test_team.py) does not cover: nine Crazyflies taking
off from a 3 x 3 floor grid 0.5 m apart and landing in the opposite corner of a room, and six
crossing the course's flappy-bird map head-on, three each way. Each is flown by ``qnav fly
--team`` as a user would, and judged here from the written files alone: every drone within
0.1 m of its goal, and no pair inside the ellipsoid at any flown step (``brute``'s double
loop, not the team code's closest pair)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from brute import team_folder_separation

from qnav_core.cli.commands import main

COURSE = Path(__file__).resolve().parents[1] / "data" / "real_maps"
ROOM = "boundary 0 0 0 5 5 2.5\n"
HEADER = "name,sx,sy,sz,gx,gy,gz,drone"


def floor_grid() -> str:
    rows = [HEADER]
    for i in range(3):
        for j in range(3):
            x, y = 0.5 + 0.5 * i, 0.5 + 0.5 * j
            rows.append(f"cf{3 * i + j},{x:g},{y:g},0,{5 - x:g},{5 - y:g},0,crazyflie")
    return "\n".join(rows) + "\n"


def head_on() -> str:
    rows = [HEADER]
    for k, (y, z) in enumerate([(1.0, 5.0), (2.5, 4.5), (4.0, 5.0)]):
        rows.append(f"w{k},1.5,{y:g},{z:g},19.5,{y + 0.4:g},{z:g},crazyflie")
        rows.append(f"e{k},19.5,{y - 0.4:g},{z:g},1.5,{y:g},{z - 0.5:g},crazyflie")
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize(("case", "map_text", "team", "drones"), [
    ("floor_grid", ROOM, floor_grid(), 9),
    ("head_on", (COURSE / "ece276b_flappy_bird.txt").read_text(), head_on(), 6),
], ids=["floor_grid", "head_on"])
def test_a_target_team_flies_with_every_pair_apart(tmp_path, capsys, case, map_text, team,
                                                   drones):
    (tmp_path / "map.txt").write_text(map_text)
    (tmp_path / "team.csv").write_text(team)
    out = tmp_path / case
    code = main(["fly", str(tmp_path / "map.txt"), "--team", str(tmp_path / "team.csv"),
                 "--iterations", "400", "--seed", "0", "--no-plots", "--out", str(out)])
    report = json.loads((out / "report.json").read_text())
    assert code == 0, (report["message"], capsys.readouterr().err)
    assert len(report["drones"]) == drones
    assert all(row["status"] == "success" for row in report["drones"])
    sep = report["separation"]
    closest, goal_error = team_folder_separation(out, sep["rx_m"], sep["rz_m"])
    assert closest >= 1.0
    assert goal_error < 0.1
    assert report["closest_pair"]["d"] == pytest.approx(closest, rel=1e-9)
