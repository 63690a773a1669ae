"""``qnav bench MAP... --team TEAM.csv``: team missions as bench rows, one per map and seed,
through the same bench (``bench.run_bench``: rows streamed as teams end, resumable, a dead worker
a ``crashed`` row) and the same executor seam (local processes, or the Dask cluster).

A row says how the team ended (``status``, ``message``), how many drones it had and how many
reached their goals, the closest pair on the flown states (``closest_pair``: the two names,
``closest_d``: the normalised distance, below 1 inside the ellipsoid), the joint plan's smallest
planned distance, the joint plan's wall time, the whole run's wall time (read, plan, fly and
judge every drone), and each drone's own wall time (``drone_wall_s``: ``NAME=SECONDS`` for each
drone, its planner's time in the joint plan plus its flight's simulation). A row's identity is
its map and team file (the paths as given), its seed and ``options``, a key of every other
setting and the separation (``team_options_key``)."""

from __future__ import annotations

import hashlib
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..base.errors import QnavError
from ..base.status import Status
from ..mission.kernels import preload_kernels
from ..mission.options import MissionOptions
from ..team.plan import TeamPlanOptions
from ..team.roster import TeamFile, read_roster
from ..team.run import TeamMission, run_team
from ..world.maps import MapFile
from .bench import RowKind, bench_jobs, by_map, median, options_key

TEAM_FIELDS = ("map", "team", "seed", "status", "message", "drones", "successes",
               "closest_pair", "closest_d", "min_planned_d", "planning_time_s", "wall_time_s",
               "drone_wall_s", "options")
"""The CSV's columns."""

_NUMBERS = {"seed": int, "drones": int, "successes": int, "closest_d": float,
            "min_planned_d": float, "planning_time_s": float, "wall_time_s": float}


@dataclass(frozen=True)
class TeamJob:
    """One team mission: the map and the team file as given, the options (seed included) and
    ``--separation`` (None: the default ellipsoid)."""

    map: str
    team: str
    options: MissionOptions
    separation: tuple[float, float] | None = None
    team_budget_s: float | None = None
    """``--team-budget`` (None: the default per drone)."""


TeamTask = tuple[TeamJob, "MapFile | None", "TeamFile | None"]
"""What a worker gets: the job and the two files' bytes (read once by the client, so that a
cluster's worker needs neither file; None where the client could not read one, and then the
team reports why)."""


def team_bench_jobs(maps: Sequence[str], seeds: int, options: MissionOptions, team: str,
                    separation: tuple[float, float] | None = None,
                    team_budget_s: float | None = None) -> list[TeamJob]:
    """Every map with seeds 0..seeds-1 (``bench_jobs``' bounds), each flying ``team``."""
    return [TeamJob(path, str(team), seeded, separation, team_budget_s)
            for path, seeded in bench_jobs(maps, seeds, options)]


def team_options_key(job: TeamJob) -> str:
    """12 hex digits naming every setting but the seed, and the separation."""
    text = f"{options_key(job.options)} separation={job.separation}"
    if job.team_budget_s is not None:  # (absent: the key of a row written before the budget)
        text += f" team_budget={job.team_budget_s}"
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _label(job: TeamJob | TeamTask) -> dict:
    job = job[0] if isinstance(job, tuple) else job
    return {"map": job.map, "team": job.team, "seed": job.options.seed,
            "options": team_options_key(job)}


def _tasks(jobs: Sequence[TeamJob]) -> list[TeamTask]:
    maps: dict[str, MapFile | None] = {}
    teams: dict[str, TeamFile | None] = {}
    for job in jobs:
        for files, path, read in ((maps, job.map, MapFile.read), (teams, job.team, TeamFile.read)):
            if path not in files:
                try:
                    files[path] = read(path)
                except QnavError:
                    files[path] = None
    return [(job, maps[job.map], teams[job.team]) for job in jobs]


def _bench_team_one(task: TeamTask) -> dict:
    """One team of ``qnav bench --team``, in a worker: never raises (a crash becomes a row)."""
    job, map_file, team_file = task
    try:
        preload_kernels()  # once a process, as a mission's bench does
        started = time.perf_counter()
        outcome = run_team(map_file or job.map, team_file or job.team, job.options,
                           separation=job.separation,
                           team_options=TeamPlanOptions(time_budget_s=job.team_budget_s))
        wall = time.perf_counter() - started
        try:
            size = len(read_roster(team_file or job.team, job.options.flight.drone).members)
        except QnavError:
            size = None
        return team_row(outcome, wall, size)
    except Exception as err:  # noqa: BLE001 - one failing team must not stop the others
        return {"status": Status.ERROR, "message": f"{type(err).__name__}: {err}"}


def team_row(outcome: TeamMission, wall_time_s: float, size: int | None) -> dict:
    """A row's figures from a team's outcome (its report and each drone's mission)."""
    report = outcome.report
    pair = report.closest_pair
    drone_wall = []
    for name, mission in outcome.missions.items():
        parts = (mission.report.planning_time_s, mission.report.simulation_wall_time_s)
        drone_wall.append(f"{name}={sum(p or 0.0 for p in parts):.3f}")
    return {
        "status": report.status,
        "message": report.message,
        "drones": size,
        "successes": sum(row["status"] == Status.SUCCESS for row in report.drones),
        "closest_pair": " ".join(pair["drones"]) if pair else None,
        "closest_d": pair["d"] if pair else None,
        "min_planned_d": report.min_planned_d,
        "planning_time_s": report.planning_time_s,
        "wall_time_s": wall_time_s,
        "drone_wall_s": " ".join(drone_wall) or None,
    }


TEAMS = RowKind(TEAM_FIELDS, ("map", "team", "seed", "options"), _NUMBERS, _bench_team_one,
                _tasks, _label)
"""A team's row."""


def team_bench_summary(rows: list[dict]) -> str:
    """Per map: teams that succeeded, drones that did, and medians of the main figures."""
    header = (f"{'map':<16} {'teams':>8} {'drones':>9} {'plan s':>7} {'wall s':>7}"
              f" {'closest d':>9}")
    lines = [header, "-" * len(header)]
    for name, group, ok in by_map(rows):
        drones = sum(r.get("drones") or 0 for r in group)
        reached = sum(r.get("successes") or 0 for r in group)
        lines.append(
            f"{Path(name).stem:<16} {ok:>4}/{len(group):<3} {reached:>4}/{drones:<4}"
            f" {median(r.get('planning_time_s') for r in group):>7.2f}"
            f" {median(r.get('wall_time_s') for r in group):>7.2f}"
            f" {median(r.get('closest_d') for r in group):>9.2f}")
    return "\n".join(lines)
