"""What a mission ends with: its ``Status`` (``base.status``: it knows its exit code) and its typed report,
the contract that ``report.json`` holds. One function writes it, one reads it back."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..base.errors import QnavError
from ..base.status import MISSION_STATUSES, Status


class ReportError(QnavError):
    """A report.json that is not a mission report of qnav's."""


@dataclass
class MissionReport:
    """report.json: everything a mission decided and measured (SI units; None: not reached)."""

    status: Status = Status.INVALID_INPUT
    message: str = ""
    qnav_version: str = ""
    map: str = ""
    seed: int = 0
    parameters: dict[str, Any] = field(default_factory=dict)
    """Every setting by name (``settings.parameters``), as flown."""
    drone: str | None = None
    start: list[float] | None = None
    goal: list[float] | None = None
    margin_m: float | None = None
    """The judged margin: the verdict's inflation."""
    planning_margin_m: float | None = None
    """The margin planned in: the judged one plus the tracking allowance."""
    curve_margin_m: float | None = None
    """The margin the trajectory's curve was kept in (halfway into the allowance): what the
    export's re-fit keeps its curve in too."""
    notes: list[str] = field(default_factory=list)
    planning_time_s: float | None = None
    plan_iterations: int | None = None
    plan_nodes: int | None = None
    plan_stop: str | None = None
    """Which rule ended the planner's search (``planning.common.Stop``)."""
    path_length_m: float | None = None
    trajectory_time_s: float | None = None
    """Wall time spent building the trajectory."""
    trajectory_duration_s: float | None = None
    trajectory_waypoints: int | None = None
    point_mass_time_s: float | None = None
    """Fastest rest-to-rest time over the path's length within the limits (a lower bound)."""
    simulation_wall_time_s: float | None = None
    flight_time_s: float | None = None
    """When the final hold at the goal began."""
    flight_vs_point_mass: float | None = None
    goal_error_m: float | None = None
    tracking_rms_m: float | None = None
    tracking_max_m: float | None = None
    max_speed_mps: float | None = None
    max_tilt_deg: float | None = None
    collision: bool | None = None
    min_clearance_m: float | None = None
    """Distance from the flown positions to the raw obstacles and boundary, minus the drone's
    half-size (negative: the body touched something)."""
    first_collision_s: float | None = None

    @property
    def exit_code(self) -> int:
        return Status(self.status).exit_code

    @property
    def ok(self) -> bool:
        return self.status == Status.SUCCESS

    def update(self, **values: Any) -> None:
        """Set several fields at once (unknown names are a programming error)."""
        for name, value in values.items():
            if name not in _FIELDS:
                raise AttributeError(f"MissionReport has no field {name!r}")
            setattr(self, name, value)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: every field, non-finite floats as null."""
        return {f.name: _jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: Any, source: str = "report.json") -> MissionReport:
        """A report read back; ReportError names the broken item."""
        if not isinstance(data, dict):
            raise ReportError(f"{source}: not a JSON object")
        known = {k: v for k, v in data.items() if k in _FIELDS}
        if known.get("status") not in MISSION_STATUSES:
            raise ReportError(f"{source}: status {data.get('status')!r} is not one of"
                              f" {', '.join(s.value for s in MISSION_STATUSES)}")
        known["status"] = Status(known["status"])
        for name in ("parameters",):
            if not isinstance(known.get(name, {}), dict):
                raise ReportError(f"{source}: {name} is not an object")
        for name in ("notes",):
            if not isinstance(known.get(name, []), list):
                raise ReportError(f"{source}: {name} is not a list")
        for f in dataclasses.fields(cls):
            value = known.get(f.name)
            if f.name.endswith(("_m", "_s", "_mps", "_deg")) and value is not None:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ReportError(f"{source}: {f.name} is not a number ({value!r})")
        return cls(**known)

    @classmethod
    def read(cls, path: Path) -> MissionReport:
        """report.json, its cost bounded before it is parsed (``read_report_json``)."""
        return cls.from_dict(read_report_json(path), str(path))


def read_report_json(path: Path) -> Any:
    """The JSON of a report.json (a mission's or a team's), its cost bounded before it is parsed
    (``MAX_REPORT_BYTES``, ``MAX_REPORT_DEPTH``): a tampered one is a ReportError, never a
    RecursionError or a read without end."""
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_REPORT_BYTES + 1)
    except OSError as err:
        raise ReportError(f"{path}: not readable JSON ({err})") from None
    if len(raw) > MAX_REPORT_BYTES:
        raise ReportError(f"{path}: larger than {MAX_REPORT_BYTES // 2**20} MiB, not a report"
                          " of qnav fly")
    try:
        text = raw.decode("utf-8")
        depth = json_depth(text)
        if depth > MAX_REPORT_DEPTH:
            raise ReportError(f"{path}: nested {depth} deep, more than the"
                              f" {MAX_REPORT_DEPTH} a report of qnav fly may be")
        return json.loads(text)
    except (UnicodeDecodeError, ValueError) as err:
        raise ReportError(f"{path}: not readable JSON ({err})") from None


MAX_REPORT_BYTES = 2**20
"""A report of qnav fly is a few kilobytes; anything over a mebibyte is not one."""
MAX_REPORT_DEPTH = 16
"""A report nests two or three deep (``parameters``, a point's list); the JSON parser recurses
once per level, so a deeper file is refused before it is parsed."""
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def json_depth(text: str) -> int:
    """How deep ``text``'s arrays and objects nest, its strings left out: what parsing it costs
    in recursion."""
    depth = deepest = 0
    for char in _JSON_STRING.sub("", text):
        if char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


_FIELDS = {f.name for f in dataclasses.fields(MissionReport)}


def _jsonable(value: Any) -> Any:
    if isinstance(value, Status):
        return value.value
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value
