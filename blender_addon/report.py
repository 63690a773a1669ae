"""The last mission's report as the panel writes it, from the scene's copy of it
(``work.record_report``): the numbers rounded as the status line rounds them (the mission's
message, ``mission.run``: seconds to 0.01, the tracking RMS to 0.1 cm, clearances to 1 mm), a
reason wherever a number is missing, the clearance beside the margin, the map and the settings
it was made with, and whether the scene's settings still are those. No bpy here."""

from __future__ import annotations

import json
import math
from typing import Any

ROWS = (("Path length", "last_path_length", 1.0, "m", 2),
        ("Flight time", "last_flight_time", 1.0, "s", 2),
        ("Tracking RMS", "last_tracking_rms", 100.0, "cm", 1),
        ("Min clearance", "last_min_clearance", 1.0, "m", 3))
"""Label, property, factor, unit and decimals of each number (decimals as the status line)."""

WHY_MISSING = {"invalid_input": "invalid input", "no_path": "no path found",
               "infeasible": "no feasible trajectory", "timeout": "timed out",
               "collision": "collided", "error": "error"}
"""Why a number is missing, by the mission's status."""

KEY_SETTINGS = ("planner", "time_budget", "seed", "v_max", "drone")
"""The settings the report names (the rest are in report.json's ``parameters``)."""


def number(value: float, factor: float, unit: str, decimals: int) -> str:
    return f"{value * factor:.{decimals}f} {unit}"


def report_lines(s) -> list[str]:
    """The report's numbers as the panel shows them ("-" and why, where the mission did not
    get so far); the clearance beside the margin it was judged at."""
    why = WHY_MISSING.get(s.last_status, s.last_status)
    lines = []
    for label, prop, factor, unit, decimals in ROWS:
        value = getattr(s, prop)
        text = f"- ({why})" if math.isnan(value) else number(value, factor, unit, decimals)
        if prop == "last_min_clearance" and not math.isnan(value) and not math.isnan(s.last_margin):
            text += f" (margin {number(s.last_margin, 1.0, 'm', 3)})"
        lines.append(f"{label}: {text}")
    return lines


def made_with(parameters: dict[str, Any]) -> str:
    """The key settings a report was made with, in one line."""
    shown = []
    for name in KEY_SETTINGS:
        if name in parameters and parameters[name] is not None:
            value = parameters[name]
            shown.append(f"{name.replace('_', ' ')} {value:g}" if isinstance(value, float)
                         else f"{name.replace('_', ' ')} {value}")
    return ", ".join(shown)


def fingerprint(parameters: dict[str, Any], map_path: str, team_path: str = "") -> str:
    """What a report was made from, as a string to compare (settings, map file and the team
    file, if any)."""
    made_from: dict[str, Any] = {"parameters": parameters, "map": map_path}
    if team_path:
        made_from["team"] = team_path
    return json.dumps(made_from, sort_keys=True)


def team_lines(report: dict[str, Any]) -> list[str]:
    """A team's report as the panel shows it (``report`` is report.json's dict): the drones,
    the closest pair on the flown states, then a line per drone with its own verdict and the
    numbers rounded as its status line rounds them."""
    drones = report.get("drones") or []
    lines = [f"Team: {len(drones)} drone{'s' if len(drones) != 1 else ''}"
             + (f" ({', '.join(d['name'] for d in drones)})" if drones else "")]
    pair, sep = report.get("closest_pair"), report.get("separation")
    if pair:
        first, second = pair["drones"]
        lines.append(f"Closest pair: {first}-{second}, d = {pair['d']:.2f} at {pair['t_s']:.2f} s"
                     + (f" (separation {sep['rx_m']:.2f} x {sep['rz_m']:.2f} m)" if sep else ""))
    if not drones and report.get("message"):
        lines.append(report["message"])  # why no drone flew: a bad team file, no joint plan
    if report.get("unseparated"):
        lines.append(f"Not separated: {', '.join(report['unseparated'])}")
    for d in drones:
        facts = [d["status"]]
        if d.get("start_delay_s"):
            facts.append(f"delay {d['start_delay_s']:g} s")
        if d.get("flight_time_s") is not None:
            facts.append(f"flight {number(d['flight_time_s'], 1.0, 's', 2)}")
        if d.get("min_clearance_m") is not None:
            facts.append(f"clearance {number(d['min_clearance_m'], 1.0, 'm', 3)}")
        lines.append(f"{d['name']}: {', '.join(facts)}")
    return lines
