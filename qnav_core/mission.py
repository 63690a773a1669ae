"""The whole mission: read the map, plan, smooth, fly, and judge. Plain data in, plain data out.

The verdict is zero-tolerance: the flown path must stay in the open free space of the inflated
world (touching an inflated block is a collision), checked on every simulation step from the
moment the drone is at the start. Where the start or goal lies inside the margin (see the
planner's escape legs), the stretch before the drone first reaches free space and after it last
leaves it is checked against the raw obstacles grown by the drone's half-size instead.
``min_clearance_m`` is the distance from the flown positions to the raw obstacles and boundary,
minus the drone's half-size (negative: the body touched something).

Statuses, in the order they are decided: ``invalid_input``, ``no_path``, ``infeasible`` (no
trajectory within limits and free space), ``collision``, ``timeout`` (never settled at the
goal), ``success``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from . import __version__
from .maps import Map, MapError, read_map
from .planning import PlannerOptions, PlanningError, PlanResult, plan, plan_auto_margin
from .simulate import FlightLog, Wind, simulate
from .trajectory import Limits, Trajectory, TrajectoryError, TrajectoryOptions, build_trajectory
from .vehicles import DEFAULT_VEHICLE, load_vehicle
from .world import World, WorldError

TRACKING_ALLOWANCE_M = 0.03
"""Extra inflation for planning and the trajectory, on top of the judged margin: a taut path
touches the inflated obstacles at its bends, and the tracked flight deviates by millimetres
(several times the controller's helix RMS error), so the plan keeps this much room. Halved,
then dropped, with a note, when no path exists with it."""

MAX_FLIGHT_S = 3600.0
"""Longest flight simulated (an hour: far beyond any bundled map's few minutes)."""

EXIT_CODES = {"success": 0, "invalid_input": 2, "no_path": 3, "infeasible": 3,
              "collision": 4, "timeout": 4}
"""Every status a mission can end with, and the exit code ``qnav fly`` gives it."""
DESIRED_RATE_HZ = 100.0
"""Sampling rate of the desired trajectory in ``mission.npz``."""


@dataclass(frozen=True)
class MissionOptions:
    """Every knob of a mission; all of it goes into ``report.json``."""

    seed: int = 0
    planner: str = "informed"
    time_budget: float | None = 2.0
    iterations: int | None = None
    margin: float | str | None = None
    """Metres, ``"auto"``, or None for the map's own / the default."""
    step: float = 0.6
    v_max: float = 2.0
    a_max: float = 4.0
    drone: str = DEFAULT_VEHICLE
    yaw: str = "constant"
    wind_mean: tuple = (0.0, 0.0, 0.0)
    wind_gust_std: float = 0.0

    def planner_options(self) -> PlannerOptions:
        budget = self.time_budget
        if budget is None and self.iterations is None:
            budget = PlannerOptions().time_budget
        return PlannerOptions(planner=self.planner, seed=self.seed, step=self.step,
                              time_budget=budget, max_iterations=self.iterations)

    def wind(self) -> Wind | None:
        if not any(self.wind_mean) and self.wind_gust_std == 0:
            return None
        return Wind(mean=tuple(self.wind_mean), gust_std=self.wind_gust_std, seed=self.seed)


@dataclass
class Mission:
    """What a mission produced: the report (the contract) and the pieces behind it."""

    report: dict
    map: Map | None = None
    plan: PlanResult | None = None
    trajectory: Trajectory | None = None
    flight: FlightLog | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def status(self) -> str:
        return self.report["status"]

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.status]

    def arrays(self) -> dict[str, np.ndarray]:
        """The ``mission.npz`` contents (keys documented in the README)."""
        out: dict[str, np.ndarray] = {}
        if self.map is not None:
            out.update(boundary=self.map.boundary, blocks=self.map.blocks,
                       colors=self.map.colors, margin=np.array(self.report.get("margin_m", np.nan)))
            if self.map.start is not None and self.map.goal is not None:
                out.update(start=self.map.start, goal=self.map.goal)
        if self.plan is not None:
            out.update(tree_nodes=self.plan.tree_nodes, tree_parents=self.plan.tree_parents,
                       waypoints_raw=self.plan.waypoints_raw)
            out["waypoints"] = (self.trajectory.waypoints if self.trajectory is not None
                                else self.plan.waypoints)
        if self.trajectory is not None:
            samples = self.trajectory.sample(DESIRED_RATE_HZ)
            out.update(t_des=samples.t, pos_des=samples.pos, vel_des=samples.vel,
                       acc_des=samples.acc, yaw_des=samples.yaw,
                       knots=self.trajectory.knots, coeffs=self.trajectory.coeffs,
                       yaw_knots=self.trajectory.yaw_profile.values)
        if self.flight is not None:
            f = self.flight
            out.update(t=f.t, pos=f.pos, vel=f.vel, quat=f.quat, omega=f.omega,
                       rotor_speeds=f.rotor_speeds)
        return out


def point_mass_time(length: float, v_max: float, a_max: float) -> float:
    """Fastest rest-to-rest time over ``length`` metres with |v| <= v_max, |a| <= a_max: the
    bound a flight is compared with (corners ignored, so it is a lower bound)."""
    if length <= v_max**2 / a_max:
        return 2.0 * math.sqrt(length / a_max)
    return length / v_max + v_max / a_max


def judge(world: World, body: World, flight: FlightLog, half_size: float) -> dict:
    """The verdict's numbers from the flown states (see the module docstring)."""
    pos = flight.pos
    free = world.points_free(pos)
    checked = np.zeros(len(pos), dtype=bool)
    if free.any():
        first, last = np.flatnonzero(free)[[0, -1]]
        checked[first : last + 1] = True
    segment_ok = np.ones(len(pos) - 1, dtype=bool)
    both = checked[:-1] & checked[1:]
    segment_ok[both] = world.segments_free(pos[:-1][both], pos[1:][both])
    rest = ~both
    segment_ok[rest] = body.segments_free(pos[:-1][rest], pos[1:][rest])
    clearance = world.clearance(pos, boundary=True) - half_size
    return {
        "collision": bool(not segment_ok.all() or clearance.min() < 0.0),
        "min_clearance_m": float(clearance.min()),
        "first_collision_s": (float(flight.t[np.flatnonzero(~segment_ok)[0]])
                              if not segment_ok.all() else None),
    }


def run_mission(
    map_source,
    options: MissionOptions | None = None,
    *,
    start=None,
    goal=None,
    progress=None,
) -> Mission:
    """Plan, smooth, fly and judge. ``map_source`` is a path or a ``Map``; never raises for bad
    input (the report says ``invalid_input`` and why)."""
    options = options or MissionOptions()
    report: dict = {"status": "invalid_input", "qnav_version": __version__,
                    "map": str(getattr(map_source, "source", map_source)), "seed": options.seed,
                    "parameters": asdict(options)}

    def stage(name: str) -> Callable[[float, str], None]:
        def report_progress(fraction: float, text: str) -> None:
            if progress is not None:
                progress(fraction, f"{name}: {text}")
        return report_progress

    mission = Mission(report)
    try:
        map_ = map_source if isinstance(map_source, Map) else read_map(map_source)
        map_ = map_.with_mission(start=start, goal=goal)
        mission.map = map_
        for name, point in (("start", map_.start), ("goal", map_.goal)):
            if point is None:
                raise ValueError(f"{map_.source}: no {name}: give one or add a '{name}' line")
        report.update(start=map_.start.tolist(), goal=map_.goal.tolist())
        vehicle = load_vehicle(options.drone)
        judged = World(map_, None if options.margin == "auto" else options.margin)
        planner_options = options.planner_options()
        planner = plan_auto_margin if options.margin == "auto" else plan
        limits = Limits(v_max=options.v_max, a_max=options.a_max)
        traj_options = TrajectoryOptions(limits=limits, yaw=options.yaw)
        # Full allowance, then half, then none: narrow gaps may admit only a thinner one.
        for allowance in (TRACKING_ALLOWANCE_M, TRACKING_ALLOWANCE_M / 2, 0.0):
            try:
                world = World(map_, judged.margin + allowance)
                result = planner(world, map_.start, map_.goal, planner_options, stage("plan"),
                                 body_half_size=vehicle.half_size)
            except (WorldError, PlanningError):
                if allowance == 0.0:
                    raise
                continue
            if result.ok:
                break
        if result.ok and allowance < TRACKING_ALLOWANCE_M:
            mission.notes.append(f"no path with the {TRACKING_ALLOWANCE_M:g} m tracking allowance:"
                                 f" planned with {allowance:g} m")
    except (MapError, WorldError, PlanningError, ValueError) as err:
        report["message"] = str(err)
        return mission
    world = World(map_, result.margin)
    judged = World(map_, max(result.margin - allowance, vehicle.half_size))
    mission.plan = result
    mission.notes.extend(result.notes)
    report.update(margin_m=judged.margin, planning_margin_m=result.margin,
                  planning_time_s=result.planning_time_s, plan_iterations=result.iterations,
                  plan_nodes=result.node_count, notes=mission.notes)
    if not result.ok:
        report.update(status="no_path", message=result.message)
        return mission
    report["path_length_m"] = result.shortcut_cost_m
    body = World(map_, vehicle.half_size)
    legs = ~world.segments_free(result.waypoints[:-1], result.waypoints[1:])
    t0 = time.perf_counter()
    try:
        trajectory = build_trajectory(result.waypoints, world, traj_options,
                                      relaxed_legs=legs, relaxed_world=body)
    except (TrajectoryError, ValueError, np.linalg.LinAlgError) as err:
        # ValueError: no time scaling meets the limits; LinAlgError: degenerate segment times.
        report.update(status="infeasible", message=f"no feasible trajectory: {err}",
                      trajectory_time_s=time.perf_counter() - t0)
        return mission
    if trajectory.duration > MAX_FLIGHT_S:
        report.update(status="infeasible", message=f"the trajectory would take"
                      f" {trajectory.duration:.0f} s, over the {MAX_FLIGHT_S:.0f} s a flight may last",
                      trajectory_time_s=time.perf_counter() - t0)
        return mission
    mission.trajectory = trajectory
    report.update(trajectory_time_s=time.perf_counter() - t0,
                  trajectory_duration_s=trajectory.duration,
                  trajectory_waypoints=len(trajectory.waypoints),
                  point_mass_time_s=point_mass_time(result.shortcut_cost_m, options.v_max,
                                                    options.a_max))
    flight = simulate(trajectory, vehicle, wind=options.wind(), progress=stage("flight"))
    mission.flight = flight
    verdict = judge(judged, body, flight, vehicle.half_size)
    during = flight.t <= trajectory.duration
    error = flight.tracking_error[during]
    report.update(
        simulation_wall_time_s=flight.wall_time_s,
        flight_time_s=flight.hold_start_s,
        goal_error_m=float(np.linalg.norm(flight.pos[-1] - map_.goal)),
        tracking_rms_m=float(np.sqrt(np.mean(error**2))),
        tracking_max_m=float(error.max()),
        max_speed_mps=float(np.linalg.norm(flight.vel, axis=1).max()),
        max_tilt_deg=float(flight.tilt_deg.max()),
        drone=vehicle.key,
        **verdict,
    )
    if flight.hold_start_s is not None:
        report["flight_vs_point_mass"] = flight.hold_start_s / report["point_mass_time_s"]
    if verdict["collision"]:
        report.update(status="collision", message=f"collision at t = {verdict['first_collision_s']}"
                      f" s, min clearance {verdict['min_clearance_m']:.3f} m")
    elif not flight.held:
        report.update(status="timeout", message="the drone did not settle at the goal in time")
    else:
        report.update(status="success", message=f"reached the goal in {flight.hold_start_s:.2f} s,"
                      f" tracking RMS {report['tracking_rms_m'] * 100:.1f} cm")
    return mission
