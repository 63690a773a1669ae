"""From waypoints to a feasible, collision-free trajectory: the pipeline the mission calls.

1. long legs split (one polynomial cannot accelerate, cruise and brake): evenly, or, beyond
   ``UNIFORM_MAX_PIECES`` pieces, finely only where the drone speeds up and slows down;
2. minimum-snap through the waypoints with optimised segment times (``timing``), balanced so
   that every segment uses the limits about equally;
3. one uniform time scale so that speed, acceleration, thrust and tilt limits hold everywhere;
4. a collision check of the sampled trajectory (at most 1 cm apart) against the inflated world;
   where a segment's curve leaves free space, the midpoint of that segment's straight leg
   becomes a new waypoint and everything is solved again (Richter, Bry & Roy 2013), until the
   trajectory is clean or ``max_repairs`` rounds (or ``MAX_INSERTED_WAYPOINTS``) are spent:
   then ``TrajectoryError``, never a silently colliding trajectory.

Repair can only work where the waypoints' straight legs are themselves free: a leg through an
obstacle (or a waypoint outside the boundary) is refused at once, before any fitting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.errors import TrajectoryError
from ..base.settings import check_all, nested, setting
from ..world.geometry import distinct
from ..world.space import World
from .minsnap import minimum_snap
from .polynomial import Trajectory, horner
from .timing import Limits, allocate_times, balance_times, scale_to_limits
from .yaw import YAW_MODES, YawProfile

CHECK_SPACING_M = 0.01
"""Largest distance between consecutive collision-check samples of the trajectory."""


CLOSE_CORNER_M = 0.01
"""Interior waypoints closer than this to the one before are merged where the path allows."""

MAX_INSERTED_WAYPOINTS = 2000
"""Most waypoints repair may insert in all its rounds together: missions on the bundled maps
and the 26 real map files need at most 6 (slalom); thousands only come from a path no curve can
follow, and each round refits all of them (minutes and gigabytes before ``max_repairs``)."""

WILD_CURVE_FACTOR = 20.0
"""A segment whose curve is this many times longer than its straight leg counts as colliding
(and is repaired) without sampling it at 1 cm."""


@dataclass(frozen=True)
class TrajectoryOptions:
    limits: Limits = nested(Limits)
    time_method: str = "lbfgs"
    k_time: float = 1.0
    """Weight of total time against snap (sets only the pace before scaling: see ``timing``)."""
    yaw: str = setting("constant", "--yaw", "yaw: constant, or facing along the path",
                       choices=YAW_MODES)
    """``constant`` (``yaw0``) or ``follow`` (face along the path)."""
    yaw0: float = 0.0
    max_repairs: int = 12
    """Rounds of midpoint insertion before giving up."""
    max_leg: float | None = 1.0
    """Legs longer than this (metres) are split evenly first: one polynomial per long straight
    leg cannot accelerate, cruise and brake; several can. None keeps the legs as given."""
    balance: bool = True
    """Even out the segments' use of the limits (``timing.balance_times``) before scaling."""

    def __post_init__(self) -> None:
        check_all(self)


def merge_close_corners(waypoints: np.ndarray, flags: np.ndarray, world: World,
                        tolerance: float = CLOSE_CORNER_M) -> tuple[np.ndarray, np.ndarray]:
    """Drop an interior waypoint closer than ``tolerance`` to the one before it, where the leg
    that replaces its two stays free: a path that rounds an obstacle's edge in two corners a few
    millimetres apart gives the polynomials a leg too short to turn in (they overshoot it, and
    midpoint repair only makes shorter ones). The merged leg keeps either leg's flag."""
    points, out_flags = [waypoints[0]], []
    flag = bool(flags[0])
    for k in range(1, len(waypoints) - 1):
        close = np.linalg.norm(waypoints[k] - points[-1]) < tolerance
        merged_flag = flag or bool(flags[k])
        if close and (merged_flag or world.segment_free(points[-1], waypoints[k + 1])):
            flag = merged_flag
            continue
        points.append(waypoints[k])
        out_flags.append(flag)
        flag = bool(flags[k])
    points.append(waypoints[-1])
    out_flags.append(flag)
    return np.asarray(points), np.asarray(out_flags, dtype=bool)


UNIFORM_MAX_PIECES = 256
"""A leg is split into equal pieces of at most ``max_leg`` while that takes at most this many
(every leg of the bundled maps, at the default 1 m); a longer leg is split by what the limits
need instead (``leg_fractions``)."""

MIN_END_PIECES = 64
"""Least number of ``max_leg`` pieces at each end of a long leg."""

MAX_PIECE_M = 64.0
"""Longest piece of a long leg: a polynomial of a longer segment (minutes of flight) is
evaluated with such cancellation that its sampled demands are wrong (a 20 km leg was scaled
44 times too slow with pieces of kilometres)."""

MAX_END_PIECES = 1024
"""Most ``max_leg`` pieces at each end of a long leg, whatever the limits."""


def leg_fractions(length: float, max_leg: float, ramp: float) -> np.ndarray:
    """Where a leg of ``length`` m is split, as fractions of it (ending at 1). Up to
    ``UNIFORM_MAX_PIECES`` equal pieces, exactly as always. A longer leg needs short pieces
    only where the drone speeds up and slows down (``ramp``: the distance to reach v_max from
    rest, v_max^2 / (2 a_max)): ``n_end`` = clamp(ceil(2 ramp / max_leg), MIN_END_PIECES,
    MAX_END_PIECES) pieces of ``max_leg`` at each end, then pieces doubling in length towards
    the middle (so that neighbouring segment times stay within a factor of about 2, which keeps
    the minimum-snap system well conditioned). At most
    2 (n_end + ceil(log2(length / max_leg)) + 1) pieces: about 130 for a 2,000 km leg at the
    default limits, where equal 1 m pieces were 2 million."""
    k = max(1, int(np.ceil(length / max_leg)))
    if k <= UNIFORM_MAX_PIECES:
        return np.arange(1, k + 1) / k
    n_end = int(np.clip(np.ceil(2.0 * ramp / max_leg), MIN_END_PIECES, MAX_END_PIECES))
    offsets, done, piece = [], 0.0, max_leg
    while 2.0 * (done + piece) < length - piece:  # leave a middle at least one piece long
        done += piece
        offsets.append(done)
        if len(offsets) >= n_end:
            piece = min(2.0 * piece, MAX_PIECE_M)
    middle = max(1, int(np.ceil((length - 2.0 * done) / piece)))
    side = np.asarray(offsets) / length
    centre = (done + (length - 2.0 * done) * np.arange(1, middle) / middle) / length
    return np.concatenate([side, centre, (1.0 - side[::-1]), [1.0]])


def split_long_legs(waypoints: np.ndarray, flags: np.ndarray, max_leg: float,
                    ramp: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Split every leg longer than ``max_leg`` (``leg_fractions``: equal pieces, or, for a leg
    of more than ``UNIFORM_MAX_PIECES``, short pieces where the drone speeds up or slows down
    over ``ramp`` m and long ones between); each piece keeps its leg's flag. The path itself
    is unchanged (the new points lie on it, each leg ends exactly at its end point)."""
    pieces, counts = [waypoints[:1]], []
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        t = leg_fractions(float(np.linalg.norm(b - a)), max_leg, ramp)[:, None]
        pieces.append(a * (1.0 - t) + b * t)  # exactly b at t = 1
        counts.append(len(t))
    return np.vstack(pieces), np.repeat(np.asarray(flags, dtype=bool), counts)


def fit(waypoints: np.ndarray, options: TrajectoryOptions,
        initial: np.ndarray | None = None) -> Trajectory:
    """Minimum snap with optimised, limit-scaled times (``initial``: a first guess of them, see
    ``allocate_times``); no collision check."""
    times, info = allocate_times(waypoints, options.limits, options.k_time, options.time_method,
                                 initial=initial)
    allocated = times
    if options.balance:
        times = balance_times(waypoints, times, options.limits)
    times, factor = scale_to_limits(waypoints, times, options.limits)
    coeffs, cost = minimum_snap(waypoints, times)
    knots = np.r_[0.0, np.cumsum(times)]
    if options.yaw == "follow":
        yaw = YawProfile.follow(knots, waypoints)
    else:
        yaw = YawProfile.constant(knots, options.yaw0)
    return Trajectory(knots, coeffs, waypoints, yaw, cost,
                      {**info, "time_scale": factor, "allocated_s": allocated})


def known_durations(trajectory: Trajectory | None, waypoints: np.ndarray) -> np.ndarray | None:
    """Per segment of ``waypoints``, the allocated duration (before balancing and scaling: the
    optimiser's own answer) of the same segment (the same two points, to 1 um) in
    ``trajectory``, NaN where it has none; None without a trajectory."""
    if trajectory is None:
        return None
    def key(a: np.ndarray, b: np.ndarray) -> bytes:
        return np.round(np.r_[a, b] * 1e6).astype(np.int64).tobytes()

    old = trajectory.waypoints
    allocated = trajectory.info.get("allocated_s")
    if allocated is None or len(allocated) != len(old) - 1:
        return None
    durations = dict(zip((key(a, b) for a, b in zip(old[:-1], old[1:])), allocated))
    return np.array([durations.get(key(a, b), np.nan)
                     for a, b in zip(waypoints[:-1], waypoints[1:])])


def colliding_segments(trajectory: Trajectory, world: World, relaxed: np.ndarray | None = None,
                       relaxed_world: World | None = None) -> np.ndarray:
    """Indices of segments whose sampled curve (spacing <= 1 cm) is not free. Segments marked in
    ``relaxed`` (the end legs, in the margin at a start or goal) are checked against
    ``relaxed_world`` instead, and, as one run from their end of the trajectory, may be outside
    ``world``'s free space only before they first enter it (a start) or after they last leave it
    (a goal): a curve that leaves the margin and comes back into it is repaired. All the strict
    segments' samples go to one ``segments_free`` call (a city trajectory: 300 segments, 50,000
    samples), the relaxed ones segment by segment (a few end legs)."""
    n = trajectory.n_segments
    relaxed = np.zeros(n, dtype=bool) if relaxed is None else np.asarray(relaxed, dtype=bool)
    samples = _segment_samples(trajectory)
    wild = np.asarray([pos is None for pos in samples])
    bad = list(np.flatnonzero(wild))  # a curve far longer than its leg is a defect, not a path
    strict = np.flatnonzero(~relaxed & ~wild)
    if strict.size:
        counts = np.asarray([len(samples[i]) - 1 for i in strict])
        a = np.concatenate([samples[i][:-1] for i in strict])
        b = np.concatenate([samples[i][1:] for i in strict])
        blocked = np.bincount(np.repeat(np.arange(len(strict)), counts),
                              weights=~world.segments_free(a, b), minlength=len(strict))
        bad.extend(strict[blocked > 0].tolist())
    run: list[tuple[int, np.ndarray]] = []
    for i in range(n):
        if wild[i]:
            continue
        pos = samples[i]
        if relaxed[i]:
            if not relaxed_world.segments_free(pos[:-1], pos[1:]).all():
                bad.append(i)
            run.append((i, world.points_free(pos)))
            continue
        bad.extend(_re_entries(run, at_start=bool(run) and run[0][0] == 0, at_end=False))
        run = []
    bad.extend(_re_entries(run, at_start=bool(run) and run[0][0] == 0, at_end=True))
    return np.unique(np.asarray(bad, dtype=np.int64))


def _segment_samples(trajectory: Trajectory) -> list[np.ndarray | None]:
    """Each segment's curve sampled at most 1 cm apart, its ends included; None where it is
    wildly longer than its straight leg (``WILD_CURVE_FACTOR``). Evaluated in each segment's
    own polynomial, all segments at once."""
    coarse = _positions(trajectory, np.repeat(np.arange(trajectory.n_segments), 33),
                        np.tile(np.linspace(0.0, 1.0, 33), trajectory.n_segments))
    steps = np.linalg.norm(np.diff(coarse.reshape(-1, 33, 3), axis=1), axis=2)
    path_len = steps.sum(axis=1)
    legs = np.linalg.norm(np.diff(trajectory.waypoints, axis=0), axis=1)
    wild = path_len > WILD_CURVE_FACTOR * legs + 1.0
    counts = np.where(wild, 0, np.maximum(2, np.ceil(1.5 * path_len / CHECK_SPACING_M) + 1))
    counts = counts.astype(np.int64)
    seg = np.repeat(np.arange(trajectory.n_segments), counts)
    first = np.r_[0, np.cumsum(counts)[:-1]]
    u = (np.arange(counts.sum()) - first[seg]) / np.maximum(counts[seg] - 1, 1)
    pos = _positions(trajectory, seg, u)
    split = np.split(pos, np.cumsum(counts)[:-1])
    return [None if wild[i] else split[i] for i in range(trajectory.n_segments)]


def _positions(trajectory: Trajectory, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Positions (N, 3) of segments ``seg`` at fractions ``u`` of their durations."""
    tau = u * trajectory.durations[seg]
    return horner(trajectory.coeffs[seg], tau)


def _re_entries(run: list[tuple[int, np.ndarray]], at_start: bool, at_end: bool) -> list[int]:
    """The segments of a run of end-leg segments where the curve is outside free space other
    than before it first enters it (``at_start``) or after it last leaves it (``at_end``)."""
    if not run:
        return []
    owner = np.concatenate([np.full(len(free), i) for i, free in run])
    free = np.concatenate([free for _, free in run])
    allowed = np.zeros(len(free), dtype=bool)
    if free.any():
        first, last = np.flatnonzero(free)[[0, -1]]
        if at_start:
            allowed[:first] = True
        if at_end:
            allowed[last + 1:] = True
    else:
        allowed[:] = at_start or at_end
    return sorted(set(owner[~free & ~allowed].tolist()))


def _checked_input(waypoints, relaxed_legs, relaxed_world: World | None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The waypoints without exact repeats and the legs' relaxed flags; TrajectoryError for
    waypoints that are not (N, 3) finite numbers, fewer than two distinct, or flags that do not
    match the legs (or come without the world to check those legs in)."""
    try:
        points = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError("the waypoints must be numbers, (N, 3) metres") from None
    if points.ndim != 2 or points.shape[1] != 3:
        raise TrajectoryError(f"the waypoints must be (N, 3) metres, got shape {points.shape}")
    bad = np.flatnonzero(~np.isfinite(points).all(axis=1))
    if bad.size:
        raise TrajectoryError(f"waypoint {bad[0]} {points[bad[0]].tolist()} is not finite")
    keep = distinct(points, 1e-9)
    points = points[keep]
    if len(points) < 2:
        raise TrajectoryError("a trajectory needs at least two distinct waypoints")
    if relaxed_legs is None:
        return points, np.zeros(len(points) - 1, dtype=bool)
    flags = np.asarray(relaxed_legs, dtype=bool).reshape(-1)
    if len(flags) != len(keep) - 1:
        raise TrajectoryError(f"relaxed_legs has {len(flags)} flags for {len(keep) - 1} legs")
    if flags.any() and relaxed_world is None:
        raise TrajectoryError("relaxed legs need the relaxed_world they are checked in")
    # A dropped repeat's zero-length leg goes with it: the flags of the legs that remain.
    return points, flags[keep[1:]]


def _refuse_blocked_legs(waypoints: np.ndarray, relaxed: np.ndarray, world: World,
                         relaxed_world: World | None) -> None:
    """TrajectoryError, naming the leg, where a straight leg that is not relaxed is not in
    ``world``'s free space (it passes through an inflated obstacle, or a waypoint is outside the
    boundary), or a relaxed leg's waypoint is outside ``relaxed_world``'s boundary: midpoint
    repair only ever inserts points on the legs, so it could never succeed there."""
    strict = np.flatnonzero(~relaxed)
    free = world.segments_free(waypoints[strict], waypoints[strict + 1])
    if not free.all():
        k = int(strict[np.flatnonzero(~free)[0]])
        ends = waypoints[k : k + 2]
        outside = np.flatnonzero(~world.inside_boundary(ends))
        what = (f"waypoint {k + int(outside[0])} is outside the boundary" if outside.size
                else "it passes through an obstacle")
        raise TrajectoryError(
            f"leg {k} from {np.round(ends[0], 3).tolist()} to {np.round(ends[1], 3).tolist()} is not"
            f" in the free space of the world inflated by {world.margin:g} m ({what}): no"
            " trajectory can follow it")
    loose = np.flatnonzero(relaxed)
    if loose.size:
        ends = np.unique(np.r_[loose, loose + 1])
        inside = relaxed_world.inside_boundary(waypoints[ends])
        if not inside.all():
            k = int(ends[np.flatnonzero(~inside)[0]])
            raise TrajectoryError(f"waypoint {k} {np.round(waypoints[k], 3).tolist()} of an end"
                                  " leg is outside the boundary")


def build_trajectory(
    waypoints: np.ndarray,
    world: World | None = None,
    options: TrajectoryOptions | None = None,
    *,
    relaxed_legs: np.ndarray | None = None,
    relaxed_world: World | None = None,
    warm_from: Trajectory | None = None,
) -> Trajectory:
    """The whole pipeline (see the module docstring). ``relaxed_legs`` marks legs (e.g. the way
    out of the margin at the start) that are checked against ``relaxed_world`` instead.
    ``warm_from``: a trajectory through much the same waypoints (before a map edit): its
    segments' durations start the time allocation where the segments are the same."""
    options = options or TrajectoryOptions()
    waypoints, relaxed = _checked_input(waypoints, relaxed_legs, relaxed_world)
    if world is not None:
        waypoints, relaxed = merge_close_corners(waypoints, relaxed, world)
        _refuse_blocked_legs(waypoints, relaxed, world, relaxed_world)
    if options.max_leg is not None:
        limits = options.limits
        waypoints, relaxed = split_long_legs(waypoints, relaxed, options.max_leg,
                                             limits.v_max**2 / (2.0 * limits.a_max))
    inserted = 0
    for round_ in range(options.max_repairs + 1):
        try:
            trajectory = fit(waypoints, options, known_durations(warm_from, waypoints))
        except np.linalg.LinAlgError as err:  # degenerate segment times
            raise TrajectoryError(f"the minimum-snap system is singular ({err})") from None
        if world is None:
            return trajectory
        bad = colliding_segments(trajectory, world, relaxed, relaxed_world)
        if bad.size == 0:
            trajectory.info.update(repair_rounds=round_, inserted_waypoints=inserted)
            return trajectory
        if round_ == options.max_repairs:
            break
        if inserted + len(bad) > MAX_INSERTED_WAYPOINTS:
            raise TrajectoryError(
                f"the trajectory still leaves free space in {len(bad)} segment(s) after {round_}"
                f" rounds of waypoint insertion: repairing them would insert more than"
                f" {MAX_INSERTED_WAYPOINTS:,} waypoints ({inserted:,} so far)")
        mids = 0.5 * (waypoints[bad] + waypoints[bad + 1])
        waypoints = np.insert(waypoints, bad + 1, mids, axis=0)
        relaxed = np.insert(relaxed, bad + 1, relaxed[bad])
        inserted += len(bad)
    raise TrajectoryError(
        f"the trajectory still leaves free space in {len(bad)} segment(s) after"
        f" {options.max_repairs} rounds of waypoint insertion ({inserted} waypoints added);"
        f" first at t = {trajectory.knots[bad[0]]:.2f} s near {np.round(waypoints[bad[0]], 3).tolist()}"
    )
