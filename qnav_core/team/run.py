"""A team mission: read the team, plan it jointly, fly every drone, judge each and the team.

Each drone flies its own trajectory (its start delay as a hover segment in front of it) with its
own controller in its own simulation, all in the same wind (one seed: the gusts are a function
of the team's clock, which every drone's simulation shares from t = 0), and is judged by the
single-drone zero-tolerance verdict (``mission.run.judge``) in its map's free spaces, without the
planning-only blocks of the joint plan. The team verdict is then taken on the flown states, not
on the plan: every flight on one clock (the simulation's rate, from t = 0; a drone whose flight
ended stays at its last state), and every pair's normalised ellipsoid distance must stay at or
above 1 at every step.

Team statuses: the first drone's (in the team file's order) that did not succeed; else
``collision`` when a pair entered the ellipsoid; else ``success``. Planning that finds no joint
plan is ``no_path`` (exit 3), naming the drones; bad input is ``invalid_input`` (exit 2).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..base.errors import QnavError, TeamPlanningError
from ..base.settings import parameters
from ..base.status import Status
from ..flight.simulate import simulate
from ..mission.options import MissionOptions
from ..mission.results import MissionReport
from ..mission.run import Mission, Progress, conclude, flight_figures, judge, point_mass_time
from ..planning import path_length
from ..trajectory import Trajectory, YawProfile
from ..world.maps import Map, MapFile, read_map
from .plan import PlannedDrone, TeamPlan, TeamPlanOptions, drone_progress, plan_team
from .roster import Roster, TeamFile, check_roster, read_roster
from .separation import ClosestPair, Separation, closest_pair, common_clock


def delayed(trajectory: Trajectory, delay_s: float) -> Trajectory:
    """``trajectory`` after ``delay_s`` seconds of hovering at its start: one constant segment
    in front (``mission.run.hover``'s form), the rest shifted in time."""
    if delay_s <= 0.0:
        return trajectory
    hold = np.zeros((1, 3, 8))
    hold[0, :, 0] = trajectory.waypoints[0]
    yaw = trajectory.yaw_profile
    return Trajectory(
        np.r_[0.0, delay_s + trajectory.knots], np.vstack([hold, trajectory.coeffs]),
        np.vstack([trajectory.waypoints[:1], trajectory.waypoints]),
        YawProfile(np.r_[0.0, delay_s + yaw.knots], np.r_[yaw.values[:1], yaw.values]),
        trajectory.snap_cost, {**trajectory.info, "start_delay_s": delay_s})


@dataclass
class TeamReport:
    """The team's report.json (SI units; None: not reached)."""

    status: Status = Status.INVALID_INPUT
    message: str = ""
    qnav_version: str = __version__
    map: str = ""
    team: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    separation: dict | None = None
    """The ellipsoid used: rx_m, ry_m, rz_m."""
    planning_factor: float | None = None
    order: list[str] | None = None
    """The priority order of the joint plan."""
    planning_time_s: float | None = None
    team_time_s: float | None = None
    """From t = 0 until the last drone holds at its goal (start delays included)."""
    min_planned_d: float | None = None
    closest_pair: dict | None = None
    """On the flown states: ``drones`` (two names), ``t_s``, ``d`` (normalised distance)."""
    drones: list[dict] = field(default_factory=list)
    """Per drone, in the team file's order: its name and its mission's own figures."""
    unseparated: list[str] | None = None
    """The drones no joint plan could separate (``no_path``)."""
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        out = dict(self.__dict__)
        out["status"] = str(self.status)
        return out

    @property
    def exit_code(self) -> int:
        return self.status.exit_code


@dataclass
class TeamMission:
    report: TeamReport
    map: Map | None = None
    plan: TeamPlan | None = None
    missions: dict[str, Mission] = field(default_factory=dict)
    """Each drone's mission (its report, plan, delayed trajectory and flight), by name."""
    t: np.ndarray | None = None
    """The common clock of the flights (s) and every drone's position on it, (N, K, 3)."""
    pos: np.ndarray | None = None


DRONE_FIGURES = ("status", "message", "drone", "goal_error_m", "tracking_rms_m",
                 "tracking_max_m", "min_clearance_m", "flight_time_s", "trajectory_duration_s",
                 "path_length_m", "collision")
"""What the team report repeats of each drone's own report (the rest is in DIR/NAME/)."""


def plan_team_mission(map_source: str | Map | MapFile,
                      team_path: str | Path | TeamFile | Roster,
                      options: MissionOptions | None = None, *,
                      separation: tuple[float, float] | None = None,
                      team_options: TeamPlanOptions | None = None,
                      progress: Progress | None = None) -> TeamMission:
    """Read the team and find its joint plan (``qnav plan --team``, and ``run_team``'s first
    half); the report says why where there is none (``plan`` stays None). The map and the team
    file may come as their bytes (``MapFile``, ``TeamFile``: a bench's worker on a cluster),
    the team as a roster already read (the add-on's scene markers). ``progress`` hears
    ``plan: NAME (k of K): ...``."""
    options = options or MissionOptions()
    team_options = team_options or TeamPlanOptions()
    given = team_path if isinstance(team_path, Roster) else None
    report = TeamReport(map=str(getattr(map_source, "source", map_source)),
                        team=given.source if given else str(getattr(team_path, "source",
                                                                    team_path)),
                        parameters=parameters(options), planning_factor=team_options.factor)
    outcome = TeamMission(report)
    try:
        outcome.map = map_ = (map_source if isinstance(map_source, Map)
                              else map_source.parse() if isinstance(map_source, MapFile)
                              else read_map(map_source))
        roster = given or read_roster(team_path, options.flight.drone)
        vehicles = roster.vehicles()
        sep = Separation.chosen(separation, vehicles)
        report.separation = sep.to_dict()
        team = check_roster(roster, map_, sep, options.margin)
        t0 = time.perf_counter()
        plan = plan_team(team, map_, sep, options, team_options, progress)
    except TeamPlanningError as err:
        report.status, report.message = Status.NO_PATH, str(err)
        report.unseparated = list(err.drones)
        return outcome
    except QnavError as err:
        report.message = str(err)
        return outcome
    outcome.plan = plan
    report.planning_time_s = time.perf_counter() - t0
    report.order, report.min_planned_d = list(plan.order), plan.min_planned_d
    report.notes.extend(plan.notes)
    report.status = Status.SUCCESS
    report.message = (f"a joint plan for {len(plan.drones)} drones, closest planned pair"
                      f" d = {plan.min_planned_d:.2f}")
    return outcome


def run_team(map_source: str | Map | MapFile, team_path: str | Path | TeamFile | Roster,
             options: MissionOptions | None = None, *,
             separation: tuple[float, float] | None = None,
             team_options: TeamPlanOptions | None = None,
             progress: Progress | None = None) -> TeamMission:
    """Read, plan, fly and judge a team; never raises for bad input or for a team that cannot
    be planned (the report says why): only qnav's own errors are caught. ``progress(fraction,
    text)`` hears ``plan: NAME (k of K): ...`` over the first half and ``flight: NAME (k of K):
    ...`` over the second."""
    options = options or MissionOptions()
    progress = progress or _silent
    outcome = plan_team_mission(map_source, team_path, options, separation=separation,
                                team_options=team_options,
                                progress=lambda f, text: progress(0.5 * f, text))
    if outcome.plan is None:
        return outcome
    count = len(outcome.plan.drones)
    second_half = lambda f, text: progress(0.5 + 0.5 * f, text)  # noqa: E731
    for k, drone in enumerate(outcome.plan.drones):
        flown = drone_progress(second_half, "flight", k, count, drone.name)
        outcome.missions[drone.name] = mission = _fly_drone(drone, outcome.map, options, k,
                                                            flown)
        flown(1.0, f"flown, {mission.status}")
    _judge_team(outcome, outcome.plan.separation)
    return outcome


def plan_record(outcome: TeamMission) -> dict:
    """``qnav plan --team``'s file: the team's planning figures and, per drone in the team
    file's order, its start delay, its trajectory (``knots``, s, from its own t = 0, before
    the delay; ``coeffs`` (M, 3, 8), ascending powers of each piece's local time) and its own
    plan (as ``qnav plan`` writes one)."""
    record = {key: value for key, value in outcome.report.to_dict().items()
              if key not in ("closest_pair", "drones", "team_time_s")}
    record["drones"] = [] if outcome.plan is None else [
        {"name": d.name, "drone": d.member.vehicle.key, "start_delay_s": d.delay_s,
         "trajectory_duration_s": d.trajectory.duration, "extra_blocks": d.extra_blocks,
         "trajectory": {"knots": d.trajectory.knots.tolist(),
                        "coeffs": d.trajectory.coeffs.tolist()},
         "plan": d.plan.to_dict()} for d in outcome.plan.drones]
    return record


def _silent(fraction: float, text: str) -> None:
    """No progress shown."""


def _fly_drone(drone: PlannedDrone, map_: Map, options: MissionOptions, k: int,
               progress: Progress | None = None) -> Mission:
    """One drone's flight and single-drone verdict, reported as its own mission."""
    member = drone.member.member
    trajectory = delayed(drone.trajectory, drone.delay_s)
    report = MissionReport(qnav_version=__version__, map=map_.source, seed=options.seed + k,
                           parameters=parameters(options), start=member.start.tolist(),
                           goal=member.goal.tolist())
    mission = Mission(report, map_.with_mission(member.start, member.goal), drone.spaces,
                      drone.plan, trajectory)
    margins = drone.spaces.margins
    limits = options.trajectory.limits
    report.update(margin_m=margins.judged, planning_margin_m=margins.planning,
                  curve_margin_m=margins.curve, planning_time_s=drone.plan.planning_time_s,
                  plan_iterations=drone.plan.iterations, plan_nodes=drone.plan.node_count,
                  plan_stop=drone.plan.stop, path_length_m=drone.plan.shortcut_cost_m,
                  trajectory_duration_s=trajectory.duration,
                  trajectory_waypoints=len(trajectory.waypoints),
                  point_mass_time_s=_point_mass(drone, limits),
                  notes=mission.notes)
    mission.notes.extend(drone.plan.notes)
    if drone.delay_s:
        mission.notes.append(f"start delay {drone.delay_s:g} s (team plan): hovers at the start")
    if drone.extra_blocks:
        mission.notes.append(f"planned around {drone.extra_blocks} blocks where other drones"
                             " were (team plan; not judged)")
    mission.flight = flight = simulate(trajectory, drone.member.vehicle,
                                       wind=options.flight.wind_model(options.seed),
                                       progress=progress)
    mission.notes.extend(flight.notes)
    verdict = judge(drone.spaces, flight)
    report.update(drone=drone.member.vehicle.key, collision=verdict.collision,
                  min_clearance_m=verdict.min_clearance_m,
                  first_collision_s=verdict.first_collision_s,
                  **flight_figures(flight, trajectory, member.goal))
    if report.flight_time_s is not None:  # its own flight: from when it sets off
        report.flight_time_s -= drone.delay_s
    conclude(mission)
    return mission


def _point_mass(drone: PlannedDrone, limits) -> float:
    return point_mass_time(path_length(drone.plan.waypoints), limits.v_max, limits.a_max)


def _judge_team(outcome: TeamMission, separation: Separation) -> None:
    report = outcome.report
    names = list(outcome.missions)
    flights = [m.flight for m in outcome.missions.values()]
    outcome.t, outcome.pos = common_clock([f.t for f in flights], [f.pos for f in flights])
    pair: ClosestPair | None = closest_pair(outcome.t, outcome.pos, separation)
    if pair is not None:
        report.closest_pair = {"drones": [names[pair.first], names[pair.second]],
                               "t_s": pair.t, "d": pair.d}
    for name, mission in outcome.missions.items():
        row = {"name": name, "start_delay_s": outcome.plan.drones[names.index(name)].delay_s}
        row.update({key: getattr(mission.report, key) for key in DRONE_FIGURES})
        row["status"] = str(row["status"])
        report.drones.append(row)
    holds = [m.flight.hold_start_s for m in outcome.missions.values()]
    if all(h is not None for h in holds):
        report.team_time_s = float(max(holds))
    failed = [(n, m) for n, m in outcome.missions.items() if m.status != Status.SUCCESS]
    if failed:
        name, mission = failed[0]
        report.status = mission.status
        report.message = (f"{len(failed)} of {len(names)} drones failed; {name}:"
                          f" {mission.report.message}")
    elif pair is not None and pair.d < 1.0:
        report.status = Status.COLLISION
        report.message = (f"{names[pair.first]} and {names[pair.second]} came within the"
                          f" separation ellipsoid at t = {pair.t:.3f} s (d = {pair.d:.3f})")
    else:
        report.status = Status.SUCCESS
        closest = (f", closest pair {names[pair.first]}-{names[pair.second]} d = {pair.d:.2f}"
                   if pair is not None else "")
        report.message = f"all {len(names)} drones reached their goals{closest}"
