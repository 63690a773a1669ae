"""A team's ``crazyflies.yaml``: the swarm's robots as Crazyswarm2 reads them
(``crazyflie/config/crazyflies.yaml`` of IMRCLab/crazyswarm2, ``fileversion: 3``): under
``robots``, each Crazyflie's ``enabled``, ``uri``, ``initial_position [x, y, z]`` (where it stands
before take-off, in the motion-capture frame) and ``type`` (a key of ``robot_types``); then the
one robot type used, as Crazyswarm2 ships it (``cf21``: one marker tracked by
librigidbodytracker), and ``all.firmware_params.commander.enHighLevel: 1`` (the high-level
commander, which runs uploaded trajectories). Written by hand: the few keys need no YAML
library, and every value is a plain number, word or address.

The radio addresses qnav cannot know: each ``uri`` follows the Crazyswarm's convention
``0xE7E7E7E7<X>`` with X the drone's number (1, 2, ... in the team file's order) in hexadecimal,
on radio 0, channel 80, 2 Mbit/s (``URI_FORMAT``), and a comment says to set the real one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..base.errors import ExportError

URI_FORMAT = "radio://0/80/2M/{address:010X}"
"""Where each Crazyflie is assumed to listen: radio 0, channel 80, 2M, address ``ADDRESS_BASE +
n`` (the drone's number n in the team file: cf1 0xE7E7E7E701, the tenth 0xE7E7E7E70A)."""
ADDRESS_BASE = 0xE7E7E7E700
ROBOT_TYPE = "cf21"
GROUND_M = 1e-6
"""A start this close above what the drone stands on is on it: no take-off before the trajectory."""
ROS_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*", re.ASCII)
"""What Crazyswarm2 can name a robot: its ROS 2 node and topics are named after it (``/NAME/...``),
and a ROS 2 name token starts with a letter and holds letters, digits and underscores only."""
_YAML_WORDS = {"y", "n", "yes", "no", "on", "off", "true", "false", "null"}
"""Names a YAML 1.1 reader (PyYAML, ROS 2's launch) would read as a boolean or null: quoted."""


@dataclass(frozen=True)
class SwarmRobot:
    """One Crazyflie of the swarm file: its name, number in the team file (from 1), where it
    stands before take-off and where it starts (room frame, m), and its start delay (s)."""

    name: str
    number: int
    standing: np.ndarray
    start: np.ndarray
    delay_s: float

    @property
    def uri(self) -> str:
        return URI_FORMAT.format(address=ADDRESS_BASE + self.number)


def check_robot_name(name: str, source: str) -> None:
    """ExportError unless Crazyswarm2 can use ``name`` as a robot's name (``ROS_NAME``)."""
    if not ROS_NAME.fullmatch(name):
        raise ExportError(f"{source}: drone {name!r}: Crazyswarm2 names its ROS 2 topics after"
                          " each robot, so a name must start with a letter and hold only letters,"
                          " digits and '_': rename it in the team file and fly the team again")


def _number(value: float) -> str:
    """A coordinate as YAML reads it back exactly (``repr`` round-trips; no ``-0.0``)."""
    return repr(float(value) + 0.0)


def _key(name: str) -> str:
    return f'"{name}"' if name.lower() in _YAML_WORDS else name


def crazyflies_yaml(robots: list[SwarmRobot], source: str, csv_names: list[str]) -> str:
    """The file's text: comments saying how to fly the exported trajectories, then the keys."""
    lines = [
        f"# qnav: Crazyswarm2 crazyflies.yaml for the team of {source} ({len(robots)}"
        " Crazyflies).",
        "# EDIT BEFORE FLYING: every uri below is a placeholder by qnav's rule,"
        " radio://0/80/2M/E7E7E7E7NN",
        "# with NN the drone's number in the team file in hexadecimal (the Crazyswarm's address"
        " convention);",
        "# set each to its Crazyflie's real radio, channel, data rate and address.",
        "# initial_position: where the Crazyflie stands before take-off, straight below its start,"
        " in the",
        "# CSVs' frame (qnav's world frame shifted to --frame-origin), metres.",
        "# To fly: upload each NAME.csv to its Crazyflie as trajectory 0 (uploadTrajectory(0, 0,"
        " traj)),",
        "# take every Crazyflie off straight up to its start (the height in its comment; none for"
        " a start on",
        "# the floor or a block's top, whose trajectory takes off itself), then start them",
        "# all with one broadcast, allcfs.startTrajectory(0): a drone with a start delay holds"
        " still at",
        "# its start for that long first (the first piece of its CSV), as the team was planned"
        " and flown.",
        "fileversion: 3",
        "",
        "robots:",
    ]
    for robot, csv_name in zip(robots, csv_names, strict=True):
        height = float(robot.start[2] - robot.standing[2])
        takeoff = (f"take off to {height:.3f} m above where it stands" if height > GROUND_M
                   else "starts where it stands: its trajectory takes off")
        lines += [
            f"  {_key(robot.name)}:  # {csv_name}: {takeoff}; start delay {robot.delay_s:g} s",
            "    enabled: true",
            f"    uri: {robot.uri}  # EDIT: this Crazyflie's real address",
            "    initial_position: [" + ", ".join(_number(v) for v in robot.standing) + "]",
            f"    type: {ROBOT_TYPE}  # see robot_types",
        ]
    lines += [
        "",
        "robot_types:",
        f"  {ROBOT_TYPE}:",
        "    motion_capture:",
        '      tracking: "librigidbodytracker"',
        "      marker: default_single_marker",
        "      dynamics: default",
        "    big_quad: false",
        "    battery:",
        "      voltage_warning: 3.8  # V",
        "      voltage_critical: 3.7  # V",
        "",
        "all:",
        "  firmware_params:",
        "    commander:",
        "      enHighLevel: 1",
    ]
    return "\n".join(lines) + "\n"
