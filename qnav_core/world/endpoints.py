"""One classification of a mission's start and goal, used by check, plan, fly, export and the
add-on alike, so that they never disagree about what the drone will do there.

- **free**: the point is in the planning world's free space; the plan starts (ends) there.
- **on a surface** (the floor, z = zmin, or a block's top): the drone rests there. A start takes
  off (a vertical climb out of the margin, then the plan); a goal lands (the plan ends above it,
  then a vertical descent).
- **in the margin** of blocks and/or the boundary (a point on a boundary face, edge or corner
  included) but clear of the drone's body: it leaves (enters) along the shortest straight way
  out into free space, blocks and boundary together, so a corner point leaves diagonally.
- anything else is refused (``PlanningError``): outside the boundary by more than the drone's
  half-size, or closer to a block than the drone's half-size (its body would overlap it).

The legs between the point and the free space (the *end legs*) are flown and judged against the
``leg world``: the raw blocks grown by the drone's half-size (without the block it rests on), and
the boundary widened so that the body may touch or cross it by its own half-size there. Nowhere
else is any contact allowed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..base.errors import PlanningError, WorldError
from .maps import Map
from .space import LEG_WIDENING_TOLERANCE_M, World, format_point

ESCAPE_TOLERANCE = 1e-6
"""How far past the margin's surface an end leg ends, metres (free space is open)."""

SURFACE_TOLERANCE_M = LEG_WIDENING_TOLERANCE_M
"""A point within 1 mm of a floor or a block's top (above or below) rests on it."""

SAME_POINT_M = 1e-6
"""A start and goal closer than this are the same point: the drone only hovers."""


@dataclass(frozen=True)
class Support:
    """What a start or goal rests on: the floor (``block`` None) or a block (its index)."""

    block: int | None = None

    @property
    def is_floor(self) -> bool:
        return self.block is None

    def label(self, map_: Map) -> str:
        return "on the floor" if self.is_floor else f"on top of {map_.block_label(self.block)}"

    def height(self, map_: Map) -> float:
        """The surface's z, metres."""
        return float(map_.boundary[2] if self.is_floor else map_.blocks[self.block, 5])


FLOOR = Support()


def resting_blocks(supports: tuple[Support | None, ...]) -> tuple[int, ...]:
    """The blocks among ``supports`` (the end legs' world leaves them out)."""
    return tuple(s.block for s in supports if s is not None and s.block is not None)


class EndKind(StrEnum):
    FREE = "free"
    IN_MARGIN = "in_margin"
    ON_SURFACE = "on_surface"


@dataclass(frozen=True, eq=False)
class Endpoint:
    """Where a start or goal lies and what the drone does there."""

    name: str
    """``start`` or ``goal``."""
    point: np.ndarray
    """As given, metres, world frame."""
    kind: EndKind
    leg: np.ndarray
    """(K, 3) the end leg from ``point`` to where the plan begins (start) or from where it ends
    to ``point`` (goal); just ``point`` for a free one."""
    note: str
    """What the mission does there, one line, e.g. ``start on the floor: take-off to 0.30 m``."""
    support: Support | None = None
    """What it rests on (the floor or a block), or None."""

    @property
    def plan_point(self) -> np.ndarray:
        """Where the planner's path begins (start) or ends (goal)."""
        return self.leg[-1] if self.name == "start" else self.leg[0]

    @property
    def leg_length(self) -> float:
        return float(np.linalg.norm(np.diff(self.leg, axis=0), axis=1).sum())


def _directions() -> np.ndarray:
    d = np.array([v for v in itertools.product((-1, 0, 1), repeat=3) if any(v)], dtype=float)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _ray_exit(world: World, p: np.ndarray, u: np.ndarray, limit: float) -> float:
    """Distance along unit ``u`` from ``p`` to the first point outside every inflated block and
    inside the shrunk boundary (inf if beyond ``limit``)."""
    t = 0.0
    for _ in range(64):
        q = p + t * u
        advance = 0.0
        inside = np.all((q >= world.lo) & (q <= world.hi), axis=1)
        if inside.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                per_axis = np.where(u > 0, (world.hi[inside] - q) / u,
                                    np.where(u < 0, (world.lo[inside] - q) / u, np.inf))
            advance = float(per_axis.min(axis=1).max())
        for axis in range(3):
            if q[axis] <= world.bound_lo[axis]:
                if u[axis] <= 0:
                    return np.inf
                advance = max(advance, (world.bound_lo[axis] - q[axis]) / u[axis])
            elif q[axis] >= world.bound_hi[axis]:
                if u[axis] >= 0:
                    return np.inf
                advance = max(advance, (world.bound_hi[axis] - q[axis]) / u[axis])
        if advance == 0.0 and world.point_free(q):
            return t
        t += advance + ESCAPE_TOLERANCE
        if t > limit:
            return np.inf
    return np.inf


def resting_on(map_: Map, p: np.ndarray) -> Support | None:
    """What ``p`` rests on: a block (the highest top within tolerance under it), the floor, or
    nothing (None)."""
    b = map_.blocks
    on_top = (np.abs(b[:, 5] - p[2]) <= SURFACE_TOLERANCE_M) & _over(b, p)
    if on_top.any():
        return Support(int(np.flatnonzero(on_top)[np.argmax(b[on_top, 5])]))
    if abs(p[2] - map_.boundary[2]) <= SURFACE_TOLERANCE_M:
        return FLOOR
    return None


def surface_below(map_: Map, point) -> float:
    """Height of what a drone would stand on below ``point``: the top of the highest block
    under it (a storey's floor, a table), else the boundary's floor."""
    b = np.asarray(map_.blocks, dtype=float).reshape(-1, 6)
    under = _over(b, point) & (b[:, 5] <= point[2])
    return float(max(b[under, 5].max(initial=-np.inf), map_.boundary[2]))


def _over(blocks: np.ndarray, p) -> np.ndarray:
    """Which blocks' footprints (x, y, edges included) hold ``p``."""
    return ((blocks[:, 0] <= p[0]) & (p[0] <= blocks[:, 3])
            & (blocks[:, 1] <= p[1]) & (p[1] <= blocks[:, 4]))


def _refuse_unusable(world: World, p: np.ndarray, name: str, body: float,
                     support: Support | None) -> None:
    """PlanningError for a point outside the boundary by more than the body, or whose body
    overlaps a block (other than the one it rests on)."""
    where = f"{name} {format_point(p)}"
    m = world.map
    lo, hi = m.boundary[:3], m.boundary[3:]
    outside = float(np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0)))
    if outside > body:
        raise PlanningError(f"{where} is outside the boundary {format_point(lo)}-{format_point(hi)}"
                            f" by {outside:.3g} m, more than the drone's half-size {body:g} m")
    if m.n_blocks == 0:
        return
    index = np.delete(np.arange(m.n_blocks), resting_blocks((support,)))
    others = m.blocks[index]
    if len(others) == 0:
        return
    gaps = np.maximum(np.maximum(others[:, :3] - p, p - others[:, 3:]), 0.0)
    distance = np.sqrt((gaps**2).sum(axis=1))
    inside = np.all((others[:, :3] < p) & (p < others[:, 3:]), axis=1)
    k = int(np.argmin(distance))
    label = m.block_label(int(index[k]))
    if inside.any():
        raise PlanningError(f"{where} is inside {m.block_label(int(index[np.flatnonzero(inside)[0]]))}")
    if distance[k] < body:
        raise PlanningError(f"{where} is {distance[k]:.3g} m from {label}, closer than the drone's"
                            f" half-size {body:g} m: its body would overlap the block")


def _escape(world: World, legs: World, p: np.ndarray, depth: float = 0.0
            ) -> tuple[np.ndarray, float] | None:
    """The nearest free point of ``world`` grown by ``depth`` (else of ``world``) along the
    shortest straight way (26 directions) whose segment is clear in ``legs``; None if none is."""
    if depth > 0.0:
        try:
            deeper = world.obstacles.free_space(world.margin + depth)
        except WorldError:  # a margin that leaves no free space: no deeper way out
            deeper = None
        found = _escape(deeper, legs, p) if deeper is not None else None
        if found is not None:
            return found
    exits = sorted(
        (t, tuple(u)) for u in _directions()
        if np.isfinite(t := _ray_exit(world, p, u, limit=4.0 * world.margin + 1.0))
    )
    for t, u in exits:
        q = p + t * np.asarray(u)
        if legs.segment_free(p, q) and world.point_free(q):
            return q, t
    return None


def _what_is_near(world: World, p: np.ndarray) -> str:
    """The nearest obstacle of a point in the margin, for the note: a block, or the boundary's
    face, edge or corner that the point lies on (or near, or just outside)."""
    m = world.map
    lo, hi = m.boundary[:3], m.boundary[3:]
    walls = np.r_[p - lo, hi - p]
    dist, block = world.nearest_obstacle(p[None])
    if block[0] >= 0 and dist[0] < walls.min():
        return f"{dist[0]:.3g} m from {m.block_label(int(block[0]))}"
    names = [f"{'xyz'[k % 3]} = {(lo if k < 3 else hi)[k % 3]:g}" for k in range(6)]
    on = [k for k in range(6) if abs(walls[k]) <= SURFACE_TOLERANCE_M]
    out = [k for k in range(6) if walls[k] < -SURFACE_TOLERANCE_M]
    if out:
        return (f"{np.linalg.norm(np.minimum(walls[out], 0)):.3g} m outside the boundary at"
                f" {', '.join(names[k] for k in out)}")
    if on:
        what = {1: "face", 2: "edge", 3: "corner"}[len(on)]
        return f"on the boundary {what} {', '.join(names[k] for k in on)}"
    k = int(np.argmin(walls))
    return f"{walls[k]:.3g} m from the boundary face {names[k]}"


def classify_endpoint(world: World, point, name: str, body_half_size: float,
                      depth: float = 0.0) -> Endpoint:
    """Classify ``point`` in the planning ``world`` (see the module docstring); PlanningError,
    naming the distance and the block, if the drone cannot be there. An end leg leaves the
    margin by ``depth`` more where there is room (the tracking allowance: the trajectory's curve
    near the end of the leg keeps that room, as it does along the rest of the path)."""
    p = np.asarray(point, dtype=float).reshape(3)
    if not np.all(np.isfinite(p)):
        raise PlanningError(f"{name} {format_point(p)} is not a finite point")
    support = resting_on(world.map, p)
    _refuse_unusable(world, p, name, body_half_size, support)
    if world.point_free(p):
        return Endpoint(name, p, EndKind.FREE, p[None], f"{name} {format_point(p)}: free")
    legs = world.obstacles.legs(body_half_size, resting_blocks((support,)))
    if support is not None:
        return _surface_endpoint(world, legs, p, name, support, depth)
    found = _escape(world, legs, p, depth)
    near = _what_is_near(world, p)
    if found is None:
        raise PlanningError(f"{name} {format_point(p)} is {near}, inside the {world.margin:g} m"
                            " margin, and no straight way out of it is clear")
    q, t = found
    verb = "leaves" if name == "start" else "enters"
    note = (f"{name} {format_point(p)} {near}, inside the {world.margin:g} m margin: {verb} it"
            f" along the shortest straight way, {t:.3f} m to {format_point(np.round(q, 4))}"
            " (or straight along the path, where that line is clear)")
    leg = np.array([p, q]) if name == "start" else np.array([q, p])
    return Endpoint(name, p, EndKind.IN_MARGIN, leg, note)


def _surface_endpoint(world: World, legs: World, p: np.ndarray, name: str, support: Support,
                      depth: float) -> Endpoint:
    """Take-off from (landing on) a surface: straight up out of the margin, then, if a wall or a
    block is still within the margin there, the shortest way out of it."""
    surface = support.height(world.map)
    top = np.array([p[0], p[1], surface + world.margin + depth + ESCAPE_TOLERANCE])
    if depth > 0.0 and (top[2] >= world.bound_hi[2] or not legs.segment_free(p, top)):
        top[2] = surface + world.margin + ESCAPE_TOLERANCE  # no room for the allowance above
    where = f"{name} {format_point(p)} {support.label(world.map)}"
    if not legs.segment_free(p, top) or top[2] >= world.bound_hi[2]:
        raise PlanningError(f"{where}, but there is no room to climb {top[2] - p[2]:.3g} m above it")
    points = [p, top]
    if not world.point_free(top):
        found = _escape(world, legs, top, depth)
        if found is None:
            raise PlanningError(f"{where}: no straight way out of the margin above it is clear")
        points.append(found[0])
    verb = "take-off to" if name == "start" else "landing from"
    note = f"{where}: {verb} {top[2] - surface:.2f} m above it"
    if len(points) > 2:
        way = "out of" if name == "start" else "into"
        note += f", then {way} the margin to {format_point(np.round(points[-1], 4))}"
    leg = np.array(points) if name == "start" else np.array(points[::-1])
    return Endpoint(name, p, EndKind.ON_SURFACE, leg, note, support)


def classify_endpoints(world: World, start, goal, body_half_size: float,
                       depth: float = 0.0) -> tuple[Endpoint, Endpoint]:
    """Both ends of a mission (see ``classify_endpoint``)."""
    return (classify_endpoint(world, start, "start", body_half_size, depth),
            classify_endpoint(world, goal, "goal", body_half_size, depth))


def same_point(start, goal) -> bool:
    """True when the mission has nowhere to go (the drone hovers where it is)."""
    return float(np.linalg.norm(np.asarray(goal, float) - np.asarray(start, float))) < SAME_POINT_M
