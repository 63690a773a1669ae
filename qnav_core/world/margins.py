"""The margins a mission uses, resolved once, recorded in the report, and never re-derived.

- ``judged``: the verdict's inflation (the user's ``--margin``, else ``default_margin``: the
  map's ``margin`` line, else the drone's half-size plus the safety distance);
- ``planning``: what the path and the trajectory are planned in, ``judged`` plus a tracking
  allowance (a taut path touches the inflated obstacles at its bends, and the tracked flight
  deviates by millimetres, so the plan keeps this much room);
- ``body``: the drone's half-size (``vehicles.toml``), the floor of every margin;
- ``curve``: what the trajectory's curve is checked against, halfway between: the path lies on
  the planning margin's surface where it rounds an obstacle, so the polynomials need some room
  beyond it, and the tracked flight the rest of the allowance.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..base.errors import OptionsError
from ..vehicles import Vehicle, load_vehicle
from .maps import Map

SAFETY_DISTANCE_M = 0.18
"""Room for tracking error and gusts on top of the body: several times the few-centimetre RMS
error the controller is tuned for, so that a tracked trajectory keeps its body clear."""

def allowance_ladder(allowance: float) -> tuple[float, ...]:
    """The tracking allowances tried in turn (the drone's own ``tracking_allowance``, extra
    inflation for planning and the trajectory on top of the judged margin; then half of it;
    then none), each with a note: narrow gaps may admit only a thinner one."""
    return tuple(dict.fromkeys((allowance, allowance / 2, 0.0)))


@dataclass(frozen=True)
class Margins:
    """The resolved margins of one mission, metres (see the module docstring)."""

    judged: float
    planning: float
    body: float
    allowance: float
    """The tracking allowance planned with (``planning - judged`` but for rounding and floors)."""
    auto: bool = False
    """``--margin auto``: ``judged`` is the upper bound until the planner has chosen."""
    floored_from: float | None = None
    """The margin asked for, when it was below the drone's half-size and raised to it."""

    @property
    def curve(self) -> float:
        return self.judged + 0.5 * self.allowance

    @classmethod
    def exact(cls, margin: float, body: float) -> Margins:
        """Planned and judged at ``margin`` as it is, without an allowance (a problem posed in
        one given world: tests, benchmarks, references)."""
        return cls(judged=float(margin), planning=float(margin), body=float(body), allowance=0.0)

    def with_allowance(self, allowance: float) -> Margins:
        return replace(self, planning=self.judged + allowance, allowance=allowance)

    def chosen(self, planning: float) -> Margins:
        """After ``--margin auto`` chose a planning margin: the judged one below it."""
        return replace(self, planning=planning, judged=max(planning - self.allowance, self.body),
                       auto=False)

    def note(self) -> str:
        """What the user should be told about these margins (empty: nothing)."""
        if self.floored_from is None:
            return ""
        return (f"margin {self.floored_from:g} m is below the drone's half-size {self.body:g} m:"
                f" judged at {self.judged:g} m, planned at {self.planning:g} m")


def default_margin(map_: Map | None = None, vehicle: Vehicle | None = None) -> float:
    """The margin used when the user names none (the one statement of the rule): the map's own
    ``margin`` line, else the drone's half-size plus the safety distance (0.25 m for the default
    Tello)."""
    if map_ is not None and map_.margin is not None:
        return float(map_.margin)
    return (vehicle or load_vehicle()).half_size + SAFETY_DISTANCE_M



def resolve_margins(requested: float | str | None, map_: Map, vehicle: Vehicle,
                    allowance: float | None = None) -> Margins:
    """The margins for ``requested`` (metres, ``"auto"`` or None) on ``map_`` for ``vehicle``,
    planned with ``allowance`` (default: the drone's ``tracking_allowance``)."""
    if allowance is None:
        allowance = vehicle.tracking_allowance
    auto = requested == "auto"
    if requested is None or auto:
        judged = default_margin(map_, vehicle)
    else:
        judged = float(requested)
    if judged < 0:
        raise OptionsError(f"--margin: {judged:g} is outside 0 <= margin")
    floored = judged if judged < vehicle.half_size else None
    judged = max(judged, vehicle.half_size)
    return Margins(judged=judged, planning=judged + allowance, body=vehicle.half_size,
                   allowance=allowance, auto=auto, floored_from=floored)

