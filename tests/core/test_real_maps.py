"""Real map files as their authors wrote them (tests/data/real_maps, sources in SOURCES.md), with
the start and goal their authors gave: every one flies, or is correctly impossible (exit 3 where
the authors' own data says so); check and fly classify every start and goal alike."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from qnav_core.mission.results import Status
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.vehicles import load_vehicle
from qnav_core.world.endpoints import classify_endpoint
from qnav_core.world.maps import read_map
from qnav_core.world.margins import resolve_margins
from qnav_core.world.space import Obstacles

DATA = Path(__file__).resolve().parents[1] / "data" / "real_maps"
MISSIONS = tomllib.loads((DATA / "missions.toml").read_text())["mission"]


def test_the_corpus_is_large_and_sourced():
    assert len(MISSIONS) >= 25
    sources = (DATA / "SOURCES.md").read_text()
    for mission in MISSIONS:
        assert (DATA / mission["file"]).is_file()
        assert mission["file"] in sources  # every file says where it comes from


@pytest.mark.parametrize("mission", MISSIONS, ids=[m["file"] for m in MISSIONS])
def test_every_real_map_flies_or_is_correctly_impossible(mission):
    options = MissionOptions.of(seed=0, time_budget=None, iterations=mission.get("iterations", 3000))
    result = run_mission(DATA / mission["file"], options, start=mission["start"], goal=mission["goal"])
    r = result.report
    if mission["expected"] == "no_path":
        assert r.status == Status.NO_PATH and r.exit_code == 3, r.message
        return
    assert r.status == Status.SUCCESS, r.message
    assert r.collision is False and r.min_clearance_m >= 0.0  # the zero-tolerance verdict
    # Independently of the verdict: every flown position whose drone's body is clear of the
    # blocks it may rest on at either end keeps its body off every block (brute force).
    m = read_map(DATA / mission["file"])
    pos = result.flight.pos
    half = load_vehicle().half_size
    lo, hi = m.blocks[None, :, :3], m.blocks[None, :, 3:]
    gaps = np.maximum(np.maximum(lo - pos[:, None], pos[:, None] - hi), 0)
    distance = np.sqrt((gaps**2).sum(axis=2))
    resting = [b for b in range(m.n_blocks)
               for end in (mission["start"], mission["goal"])
               if abs(m.blocks[b, 5] - end[2]) < 1e-3]
    distance[:, resting] = np.inf
    assert distance.min(initial=np.inf) >= half - 1e-9
    assert np.linalg.norm(pos[-1] - np.array(mission["goal"])) < 0.05
    check_says_what_fly_did(mission, r.notes, r.planning_margin_m)


def check_says_what_fly_did(mission: dict, notes: list[str], planning_margin: float) -> None:
    """``qnav check``'s line for each point (the same classification) is the note the mission
    recorded for it, when the mission planned at the full tracking allowance (check cannot know
    that a narrow gap will make fly lower it; fly then says so in another note)."""
    m = read_map(DATA / mission["file"]).with_mission(start=mission["start"], goal=mission["goal"])
    margins = resolve_margins(None, m, load_vehicle())
    if abs(planning_margin - margins.planning) > 1e-12:
        assert any("tracking allowance" in note for note in notes)
        return
    planning = Obstacles(m).free_space(margins.planning)
    for name in ("start", "goal"):
        end = classify_endpoint(planning, getattr(m, name), name, margins.body, margins.allowance)
        assert (end.note in notes) == (end.kind != "free"), end.note


