"""A team file (TEAM.csv): one line per drone, its name, start and goal, and optionally which
drone it is. Every problem is one ``TeamError`` naming ``FILE:LINE: problem``, as a map's.

```
name,sx,sy,sz,gx,gy,gz,drone
cf1,0.5,0.5,1.5,5.5,5.5,1.5,crazyflie
```

The header is required (``REQUIRED_COLUMNS``, in any order; ``drone`` optional, else the
mission's drone). Coordinates are metres in the map's world frame (z up). ``check_roster`` then
refuses, with the drone's line, a start or goal that the single-drone classification refuses
(``world.endpoints``: the same classes as ``qnav check``) and two starts or two goals inside each
other's separation ellipsoid (naming both drones).
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..base.errors import PlanningError, QnavError, TeamError
from ..vehicles import Vehicle, load_vehicle, vehicle_names
from ..world.endpoints import Endpoint, classify_endpoints
from ..world.free_spaces import FreeSpaces, free_spaces
from ..world.maps import Map, decimal, shown
from ..world.margins import resolve_margins
from ..world.space import Obstacles, format_point
from .separation import Separation

REQUIRED_COLUMNS = ("name", "sx", "sy", "sz", "gx", "gy", "gz")
OPTIONAL_COLUMNS = ("drone",)
NAME_PATTERN = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,63}", re.ASCII)
"""A drone's name: it names its folder ``DIR/NAME/``, so a plain portable file name."""
MAX_TEAM_FILE_BYTES = 1_000_000
"""Largest team file read (a million bytes: ~25,000 drones, far beyond any swarm flown)."""


@dataclass(frozen=True, eq=False)
class Member:
    """One drone of the team as its line wrote it."""

    name: str
    start: np.ndarray
    goal: np.ndarray
    drone: str
    """Its key in ``vehicles.toml``."""
    line: int


@dataclass(frozen=True, eq=False)
class Roster:
    source: str
    members: tuple[Member, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.members)

    def vehicles(self) -> list[Vehicle]:
        return [load_vehicle(m.drone) for m in self.members]


@dataclass(frozen=True)
class TeamFile:
    """A team file's bytes and its name as given (``world.maps.MapFile``'s twin): read where the
    file is (a bench's client), parsed where the team is flown (a cluster's worker, which cannot
    see the file), with the same ``FILE:LINE`` messages."""

    source: str
    data: bytes

    @classmethod
    def read(cls, path: str | Path) -> TeamFile:
        """The file's bytes, at most ``MAX_TEAM_FILE_BYTES`` of them; TeamError if not."""
        source = str(path)
        try:
            with open(path, "rb") as handle:
                data = handle.read(MAX_TEAM_FILE_BYTES + 1)
        except OSError as err:
            raise TeamError(source, None, f"cannot read the team file: {err.strerror}") from None
        if len(data) > MAX_TEAM_FILE_BYTES:
            raise TeamError(source, None, f"over {MAX_TEAM_FILE_BYTES:,} bytes: not a team file")
        return cls(source, data)

    def parse(self, default_drone: str) -> Roster:
        """The roster (see the module docstring)."""
        try:
            text = self.data.decode("utf-8-sig")
        except UnicodeDecodeError as err:
            raise TeamError(self.source, None, f"not UTF-8 text (byte {err.start})") from None
        return parse_roster(text, self.source, default_drone)


def read_roster(path: str | Path | TeamFile, default_drone: str) -> Roster:
    """Read and check ``path`` (or a team file already read) line by line (see the module
    docstring)."""
    return (path if isinstance(path, TeamFile) else TeamFile.read(path)).parse(default_drone)


def parse_roster(text: str, source: str, default_drone: str) -> Roster:
    """The roster in ``text`` (``source`` names it in messages)."""
    rows = [(n, row) for n, row in enumerate(csv.reader(io.StringIO(text)), start=1)
            if any(cell.strip() for cell in row)]
    if not rows:
        raise TeamError(source, None, "empty: a header 'name,sx,sy,sz,gx,gy,gz' and a line per"
                        " drone expected")
    header_line, header = rows[0]
    columns = _columns(header, source, header_line)
    members: list[Member] = []
    seen: dict[str, int] = {}
    for line, row in rows[1:]:
        member = _member(row, columns, source, line, default_drone)
        if member.name in seen:
            raise TeamError(source, line, f"duplicate name {shown(member.name)} (first on line"
                            f" {seen[member.name]})")
        seen[member.name] = line
        members.append(member)
    if not members:
        raise TeamError(source, header_line, "no drones: a line per drone expected after the"
                        " header")
    return Roster(source, tuple(members))


TeamRow = tuple[str, Sequence[float], Sequence[float], str | None]
"""A drone as a team file writes it: name, start, goal and its drone (None: the mission's)."""


def roster_text(rows: list[TeamRow]) -> str:
    """A team file of ``rows`` in their order: ``parse_roster`` reads it back to the same names
    and the same numbers (each float as its ``repr``, the shortest text that reads back to it);
    the ``drone`` column only when a row names one (an empty field: the mission's drone)."""
    with_drone = any(drone for *_, drone in rows)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(REQUIRED_COLUMNS + (OPTIONAL_COLUMNS if with_drone else ()))
    for name, start, goal, drone in rows:
        numbers = [repr(float(v)) for v in (*start, *goal)]
        writer.writerow([name, *numbers] + ([drone or ""] if with_drone else []))
    return out.getvalue()


def _columns(header: list[str], source: str, line: int) -> dict[str, int]:
    names = [cell.strip().lower() for cell in header]
    for name in names:
        if name not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
            raise TeamError(source, line, f"unknown column {shown(name)}: the header is"
                            f" {','.join(REQUIRED_COLUMNS)}[,drone]")
        if names.count(name) > 1:
            raise TeamError(source, line, f"column {shown(name)} appears twice")
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise TeamError(source, line, f"missing column {', '.join(missing)}: the header is"
                        f" {','.join(REQUIRED_COLUMNS)}[,drone]")
    return {name: k for k, name in enumerate(names)}


def _member(row: list[str], columns: dict[str, int], source: str, line: int,
            default_drone: str) -> Member:
    if len(row) > len(columns):
        raise TeamError(source, line, f"{len(row)} fields, {len(columns)} columns in the header")

    def field_(name: str) -> str:
        k = columns[name]
        value = row[k].strip() if k < len(row) else ""
        if not value and name != "drone":
            raise TeamError(source, line, f"missing field {name}")
        return value

    name = field_("name")
    if not NAME_PATTERN.fullmatch(name):
        raise TeamError(source, line, f"name {shown(name)}: up to 64 letters, digits, '-', '_'"
                        " and '.', not starting with '.' (it names the drone's folder)")
    values = []
    for column in REQUIRED_COLUMNS[1:]:
        try:
            values.append(decimal(field_(column)))
        except ValueError as err:
            raise TeamError(source, line, f"{column}: {err}") from None
    drone = (field_("drone") if "drone" in columns else "") or default_drone
    if drone not in vehicle_names():
        raise TeamError(source, line, f"unknown drone {shown(drone)} for {shown(name)}: one of"
                        f" {', '.join(vehicle_names())}")
    return Member(name, np.array(values[:3]), np.array(values[3:]), drone, line)


@dataclass(frozen=True, eq=False)
class TeamMember:
    """A drone of the team in the map: its line, its vehicle, its mission's free spaces and
    its two ends as the single-drone classification found them."""

    member: Member
    vehicle: Vehicle
    spaces: FreeSpaces
    ends: tuple[Endpoint, Endpoint]

    @property
    def name(self) -> str:
        return self.member.name


def check_roster(roster: Roster, map_: Map, separation: Separation,
                 margin: float | str | None = None) -> list[TeamMember]:
    """Each drone's ends classified in its own free spaces (``margin`` as ``--margin``), then
    every pair of starts and of goals kept outside the separation ellipsoid. TeamError with the
    drone's line (the later drone's, for a pair) on the first problem."""
    obstacles = Obstacles(map_)
    team = []
    for member in roster.members:
        vehicle = load_vehicle(member.drone)
        try:
            spaces = free_spaces(obstacles, resolve_margins(margin, map_, vehicle))
            ends = classify_endpoints(spaces.planning, member.start, member.goal,
                                      vehicle.half_size, spaces.margins.allowance)
        except PlanningError as err:
            raise TeamError(roster.source, member.line, f"{member.name}: {err}") from None
        except QnavError as err:
            raise TeamError(roster.source, member.line, str(err)) from None
        team.append(TeamMember(member, vehicle, spaces, ends))
    for what in ("start", "goal"):
        points = np.array([getattr(m, what) for m in roster.members])
        for j in range(1, len(points)):
            d = separation.distance(points[:j], points[j])
            i = int(np.argmin(d))
            if d[i] < 1.0:
                a, b = roster.members[i], roster.members[j]
                raise TeamError(roster.source, b.line, f"{what}s of {a.name} (line {a.line}) and"
                                f" {b.name}, {format_point(getattr(a, what))} and"
                                f" {format_point(getattr(b, what))}, are closer than the"
                                f" separation ({separation.rx:g}, {separation.rx:g},"
                                f" {separation.rz:g} m): normalised distance {d[i]:.3g} < 1")
    return team
