"""``mission.npz`` as one typed object: ``MissionArrays``, its parts, and their validation.

The file is what Blender draws and what ``qnav export`` reads, so its schema lives here once
instead of being implied by its writer and each reader. It has four parts: the map (always),
then the plan, the trajectory and the flight, each either wholly present or wholly absent (a
mission that stopped early has only the parts it reached; a later part needs the earlier ones).

Frames and units everywhere: world frame, z up, metres, seconds, radians; quaternions are
(w, x, y, z), rotating body vectors (FLU) into the world. Arrays are float64 unless noted.

A file that is not what qnav writes raises ``MissionArraysError``: one line, ``PATH: problem``,
naming the key and what was expected and found.
"""

from __future__ import annotations

import math
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from ..base.errors import QnavError
from ..base.outputs import OutputError, write_atomic

if TYPE_CHECKING:
    from ..flight.simulate import FlightLog
    from ..planning import PlanResult
    from ..trajectory import Trajectory
    from ..world.maps import Map

DESIRED_RATE_HZ = 100.0
"""Sampling rate of the desired trajectory (``t_des`` ... ``yaw_des``)."""

_INT = "int"
_FLOAT = "float"


def _key(part: str, kind: str, shape: tuple, *, finite: bool = True, optional: bool = False,
         required: bool = False) -> Any:
    """One key of the file, stated once: its part, dtype, shape pattern and whether it must be
    finite, kept in the field's metadata (``PARTS`` and the checks are read from there). A
    pattern's letters are lengths shared between keys: B blocks, K tree nodes, R raw waypoints,
    W waypoints, S desired samples, M trajectory pieces ("M+1": one more), N flight steps."""
    metadata = {"part": part, "kind": kind, "shape": shape, "finite": finite, "optional": optional}
    return field(metadata=metadata) if required else field(default=None, metadata=metadata)


class MissionArraysError(QnavError):
    """A ``mission.npz`` (or its dict) that is not what qnav writes: ``PATH: problem``."""


def write_npz(handle: BinaryIO, arrays: Mapping[str, np.ndarray]) -> None:
    """The arrays as an uncompressed npz: a flight's states are noise to zlib (the city's
    mission.npz was 21 % smaller compressed, for 40 times the writing time: 2.6 s, not 0.07 s)."""
    np.savez(handle, **arrays)


@dataclass(frozen=True, eq=False)
class MissionArrays:
    """Every array of ``mission.npz``; ``None`` marks a part (or optional key) that is absent."""

    # --- map: always present
    boundary: np.ndarray = _key("map", _FLOAT, (6,), required=True)
    """(6,) float: the world's box, xmin, ymin, zmin, xmax, ymax, zmax (m)."""
    blocks: np.ndarray = _key("map", _FLOAT, ("B", 6), required=True)
    """(B, 6) float: the obstacles, one box per row as ``boundary`` (m); B may be 0."""
    colors: np.ndarray = _key("map", _FLOAT, ("B", 3), required=True)
    """(B, 3) float: each block's RGB colour, 0-255."""
    margin: np.ndarray = _key("map", _FLOAT, (), finite=False, required=True)
    """() float: the judged obstacle inflation (m); NaN when the mission stopped before it."""
    start: np.ndarray | None = _key("map", _FLOAT, (3,), optional=True)
    """(3,) float: the start (m), with ``goal``; absent for a map without a mission."""
    goal: np.ndarray | None = _key("map", _FLOAT, (3,), optional=True)
    """(3,) float: the goal (m), with ``start``."""
    # --- plan
    tree_nodes: np.ndarray | None = _key("plan", _FLOAT, ("K", 3))
    """(K, 3) float: the search tree's nodes (m)."""
    tree_parents: np.ndarray | None = _key("plan", _INT, ("K",), finite=False)
    """(K,) int: each node's parent index into ``tree_nodes``, -1 for a root."""
    waypoints_raw: np.ndarray | None = _key("plan", _FLOAT, ("R", 3))
    """(R, 3) float: the tree's path (m), start to goal; R = 0 without a path."""
    waypoints: np.ndarray | None = _key("plan", _FLOAT, ("W", 3))
    """(W, 3) float: the shortcut path (m); with a trajectory, the trajectory's own waypoints
    (split legs and repairs included), one per knot (W = M + 1)."""
    # --- trajectory: sampled at DESIRED_RATE_HZ from 0 to its duration, and its polynomials
    t_des: np.ndarray | None = _key("trajectory", _FLOAT, ("S",))
    """(S,) float: sample times (s), from 0 to the trajectory's duration."""
    pos_des: np.ndarray | None = _key("trajectory", _FLOAT, ("S", 3))
    """(S, 3) float: desired position (m)."""
    vel_des: np.ndarray | None = _key("trajectory", _FLOAT, ("S", 3))
    """(S, 3) float: desired velocity (m/s)."""
    acc_des: np.ndarray | None = _key("trajectory", _FLOAT, ("S", 3))
    """(S, 3) float: desired acceleration (m/s^2)."""
    yaw_des: np.ndarray | None = _key("trajectory", _FLOAT, ("S",))
    """(S,) float: desired yaw about z (rad)."""
    knots: np.ndarray | None = _key("trajectory", _FLOAT, ("M+1",))
    """(M + 1,) float: piece start times (s), 0 to the duration, non-decreasing."""
    coeffs: np.ndarray | None = _key("trajectory", _FLOAT, ("M", 3, 8))
    """(M, 3, 8) float: ``coeffs[i, axis, k]`` multiplies ``tau**k`` on piece i, tau the local
    time (s) from ``knots[i]``; axis x, y, z; gives metres (``trajectory/polynomial.py``)."""
    yaw_knots: np.ndarray | None = _key("trajectory", _FLOAT, ("M+1",), optional=True)
    """(M + 1,) float: yaw at the knots (rad), blended by a smootherstep between them; absent in
    files older than the export."""
    # --- flight: every simulation step
    t: np.ndarray | None = _key("flight", _FLOAT, ("N",))
    """(N,) float: simulation time (s)."""
    pos: np.ndarray | None = _key("flight", _FLOAT, ("N", 3))
    """(N, 3) float: flown position (m)."""
    vel: np.ndarray | None = _key("flight", _FLOAT, ("N", 3))
    """(N, 3) float: flown velocity (m/s)."""
    quat: np.ndarray | None = _key("flight", _FLOAT, ("N", 4))
    """(N, 4) float: attitude, unit quaternion (w, x, y, z), body (FLU) to world."""
    omega: np.ndarray | None = _key("flight", _FLOAT, ("N", 3))
    """(N, 3) float: body angular rates (rad/s), in the body frame."""
    rotor_speeds: np.ndarray | None = _key("flight", _FLOAT, ("N", 4))
    """(N, 4) float: rotor speeds (rad/s)."""

    @property
    def has_plan(self) -> bool:
        """The planner ran (its tree is there, even without a path)."""
        return self.tree_nodes is not None

    @property
    def has_trajectory(self) -> bool:
        """A trajectory was built: what an export needs."""
        return self.knots is not None

    @property
    def has_flight(self) -> bool:
        """The trajectory was flown in the simulation: what the video animates."""
        return self.t is not None

    @classmethod
    def from_parts(cls, map_: Map, margin: float | None, plan: PlanResult | None = None,
                   trajectory: Trajectory | None = None, flight: FlightLog | None = None,
                   desired_rate_hz: float = DESIRED_RATE_HZ) -> MissionArrays:
        """What a mission produced, as the file stores it (``margin`` None: not known, NaN)."""
        out: dict[str, np.ndarray] = {
            "boundary": map_.boundary, "blocks": map_.blocks, "colors": map_.colors,
            "margin": np.array(np.nan if margin is None else margin)}
        if map_.start is not None and map_.goal is not None:
            out.update(start=map_.start, goal=map_.goal)
        if plan is not None:
            out.update(tree_nodes=plan.tree_nodes, tree_parents=plan.tree_parents,
                       waypoints_raw=plan.waypoints_raw,
                       waypoints=trajectory.waypoints if trajectory is not None else plan.waypoints)
        if trajectory is not None:
            samples = trajectory.sample(desired_rate_hz)
            out.update(t_des=samples.t, pos_des=samples.pos, vel_des=samples.vel,
                       acc_des=samples.acc, yaw_des=samples.yaw, knots=trajectory.knots,
                       coeffs=trajectory.coeffs, yaw_knots=trajectory.yaw_profile.values)
        if flight is not None:
            out.update(t=flight.t, pos=flight.pos, vel=flight.vel, quat=flight.quat,
                       omega=flight.omega, rotor_speeds=flight.rotor_speeds)
        return cls(**out)

    def to_dict(self) -> dict[str, np.ndarray]:
        """The file's contents, in its order; absent parts left out."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}

    @classmethod
    def from_dict(cls, arrays: Mapping[str, object], source: str = "<arrays>") -> MissionArrays:
        """Checked arrays; MissionArraysError names ``source`` and the first broken key.
        Unknown keys are ignored (a newer qnav may add some)."""
        checked = _validate(arrays, str(source))
        return cls(**checked)

    def save(self, path: str | Path) -> None:
        """Write the npz (``write_npz``) atomically (``outputs.write_atomic``): a crash or a full
        disk never leaves half a file where the old one was."""
        arrays = self.to_dict()
        try:
            write_atomic(Path(path), lambda handle: write_npz(handle, arrays))
        except OSError as err:
            raise MissionArraysError(f"{path}: cannot write ({err.strerror or err})") from None
        except OutputError as err:
            raise MissionArraysError(str(err)) from None

    @classmethod
    def load(cls, path: str | Path) -> MissionArrays:
        """Read and check a ``mission.npz`` (never unpickles)."""
        path = Path(path)
        if not path.exists():
            raise MissionArraysError(f"{path}: no such file")
        if not path.is_file():
            raise MissionArraysError(f"{path}: not a file")
        try:
            with open(path, "rb") as handle:
                head = handle.read(4)
        except OSError as err:
            raise MissionArraysError(f"{path}: cannot read ({err.strerror or err})") from None
        if not head:
            raise MissionArraysError(f"{path}: empty file, not a mission.npz")
        if head != b"PK\x03\x04":
            raise MissionArraysError(f"{path}: not a mission.npz (not a zip archive)")
        arrays = {}
        try:
            check_sizes(path)
            with np.load(path, allow_pickle=False) as npz:
                for key in npz.files:
                    try:
                        arrays[key] = npz[key]
                    except ValueError as err:
                        if "Object arrays" in str(err):
                            raise MissionArraysError(f"{path}: {key}: an object array (needs"
                                                     " pickle), expected numbers") from None
                        raise MissionArraysError(f"{path}: {key}: unreadable ({err})") from None
                    except (OSError, EOFError, zipfile.BadZipFile, zlib.error) as err:
                        raise MissionArraysError(f"{path}: {key}: truncated or damaged"
                                                 f" ({err or type(err).__name__})") from None
        except MissionArraysError:
            raise
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
            raise MissionArraysError(f"{path}: not a mission.npz (truncated or damaged: {err})") from None
        return cls.from_dict(arrays, str(path))


MAX_MEMBERS = 64
"""Arrays a mission.npz may hold (qnav writes at most 26)."""
MAX_MEMBER_BYTES = 2**30
"""Bytes one array may take, uncompressed: an hour's flight at a 1 kHz step is 100 MB."""
MAX_TOTAL_BYTES = 4 * 2**30
"""Bytes all arrays may take together, uncompressed."""


def check_sizes(path: Path) -> None:
    """Bound what reading ``path`` may cost before any array is read: the members' count and
    sizes from the zip's central directory, and each array's size from its npy header, which
    must fit in its member (numpy would allocate what a header claims, 7 TiB included).
    MissionArraysError names the member's key."""
    with zipfile.ZipFile(path) as archive:
        members = archive.infolist()
        if len(members) > MAX_MEMBERS:
            raise MissionArraysError(f"{path}: {len(members)} members, more than the"
                                     f" {MAX_MEMBERS} a mission.npz may hold")
        total = 0
        for info in members:
            key = info.filename.removesuffix(".npy")
            total += info.file_size
            if info.file_size > MAX_MEMBER_BYTES or total > MAX_TOTAL_BYTES:
                raise MissionArraysError(
                    f"{path}: {key}: {info.file_size} bytes uncompressed, more than a"
                    f" mission.npz may hold ({MAX_MEMBER_BYTES} per array,"
                    f" {MAX_TOTAL_BYTES} in all)")
            if info.filename.endswith(".npy"):
                _check_header(archive, info, key, path)


def _check_header(archive: zipfile.ZipFile, info: zipfile.ZipInfo, key: str, path: Path) -> None:
    """The array's size as its npy header claims it, against the member that holds it."""
    with archive.open(info) as member:
        try:
            version = np.lib.format.read_magic(member)
            read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                    else np.lib.format.read_array_header_2_0)
            shape, _, dtype = read(member)
        except (zipfile.BadZipFile, zlib.error, EOFError) as err:
            raise MissionArraysError(f"{path}: {key}: truncated or damaged"
                                     f" ({err or type(err).__name__})") from None
        except (ValueError, OSError, SyntaxError, TypeError) as err:
            raise MissionArraysError(f"{path}: {key}: unreadable ({err})") from None
    claimed = math.prod(shape) * dtype.itemsize
    if claimed > info.file_size:
        raise MissionArraysError(f"{path}: {key}: its header claims shape {shape} of {dtype}"
                                 f" ({claimed} bytes), more than its {info.file_size} bytes")


_KEYS = fields(MissionArrays)

PARTS: dict[str, tuple[str, ...]] = {
    part: tuple(f.name for f in _KEYS if f.metadata["part"] == part)
    for part in dict.fromkeys(f.metadata["part"] for f in _KEYS)}
"""The keys of each part, in the file's order."""

OPTIONAL_IN_PART = {part: tuple(f.name for f in _KEYS
                                if f.metadata["part"] == part and f.metadata["optional"])
                    for part in PARTS}
"""Keys a part may lack: ``start`` and ``goal`` (together; a map without a mission), and
``yaw_knots`` (files written before qnav had an export; the yaw is then rebuilt)."""

_SCHEMA: dict[str, tuple[str, tuple, bool]] = {
    f.name: (f.metadata["kind"], f.metadata["shape"], f.metadata["finite"]) for f in _KEYS}
"""key: (dtype, shape pattern, must be finite), in the file's order."""


def _validate(arrays: Mapping[str, object], source: str) -> dict[str, np.ndarray]:
    """The arrays qnav's schema knows, converted and checked (see ``_SCHEMA``)."""
    present = {}
    for part, keys in PARTS.items():
        optional = OPTIONAL_IN_PART.get(part, ())
        have = [k for k in keys if k in arrays]
        needed = [k for k in keys if k not in optional]
        lacking = [k for k in needed if k not in arrays]
        if part == "map" and lacking:
            raise MissionArraysError(f"{source}: no {', '.join(lacking)} (not a mission.npz of"
                                     " qnav fly)")
        if have and lacking:
            raise MissionArraysError(f"{source}: {part} part incomplete: has {', '.join(have)} but"
                                     f" not {', '.join(lacking)}")
        present[part] = bool(have)
    if ("start" in arrays) != ("goal" in arrays):
        raise MissionArraysError(f"{source}: {'start' if 'start' in arrays else 'goal'} without"
                                 f" {'goal' if 'start' in arrays else 'start'}")
    for later, earlier in (("trajectory", "plan"), ("flight", "trajectory")):
        if present[later] and not present[earlier]:
            raise MissionArraysError(f"{source}: {later} part without the {earlier} part"
                                     f" ({', '.join(PARTS[earlier])})")
    out: dict[str, np.ndarray] = {}
    dims: dict[str, tuple[int, str]] = {}
    for key, (kind, pattern, finite) in _SCHEMA.items():
        if key not in arrays:
            continue
        array = _typed(arrays[key], key, kind, source)
        _check_shape(array, key, pattern, dims, source)
        if finite and not np.all(np.isfinite(array)):
            bad = np.argwhere(~np.isfinite(array))[0]
            where = f" at {tuple(int(i) for i in bad)}" if array.ndim else ""
            raise MissionArraysError(f"{source}: {key}: non-finite value{where}")
        out[key] = array
    _check_values(out, source)
    return out


def _typed(value: object, key: str, kind: str, source: str) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype.kind == "O":
        raise MissionArraysError(f"{source}: {key}: an object array, expected numbers")
    allowed = "iu" if kind == _INT else "fiu"
    if array.dtype.kind not in allowed:
        raise MissionArraysError(f"{source}: {key}: dtype {array.dtype}, expected"
                                 f" {'integers' if kind == _INT else 'floats'}")
    if kind == _FLOAT and array.dtype.kind != "f":
        array = array.astype(float)
    return array


def _check_shape(array: np.ndarray, key: str, pattern: tuple, dims: dict[str, tuple[int, str]],
                 source: str) -> None:
    """Match ``array.shape`` to ``pattern``, binding its letters on first sight."""
    shown = "(" + ", ".join(str(p) for p in pattern) + ("," if len(pattern) == 1 else "") + ")"
    if array.ndim != len(pattern):
        raise MissionArraysError(f"{source}: {key}: shape {array.shape}, expected {shown}")
    for size, want in zip(array.shape, pattern):
        if isinstance(want, int):
            if size != want:
                raise MissionArraysError(f"{source}: {key}: shape {array.shape}, expected {shown}")
            continue
        letter, offset = (want[0], 1) if want.endswith("+1") else (want, 0)
        if letter not in dims:
            if size - offset < 0:
                raise MissionArraysError(f"{source}: {key}: shape {array.shape}, expected {shown}")
            dims[letter] = (size - offset, key)
        value, origin = dims[letter]
        if size != value + offset:
            raise MissionArraysError(f"{source}: {key}: shape {array.shape}, expected {shown} with"
                                     f" {letter} = {value} (from {origin})")


def _check_values(out: dict[str, np.ndarray], source: str) -> None:
    """What shapes alone do not say: a box with min < max, parents in the tree, one waypoint
    per knot, knots in order."""
    boundary = out["boundary"]
    if not np.all(boundary[:3] < boundary[3:]):
        raise MissionArraysError(f"{source}: boundary: min {tuple(boundary[:3].tolist())} not below"
                                 f" max {tuple(boundary[3:].tolist())}")
    margin = float(out["margin"])
    if not math.isnan(margin) and not (math.isfinite(margin) and margin >= 0.0):
        raise MissionArraysError(f"{source}: margin: {margin}, expected a finite number >= 0 (or NaN)")
    if "tree_parents" in out:
        parents = out["tree_parents"]
        wrong = (parents < -1) | (parents >= len(parents))
        if wrong.any():
            i = int(np.flatnonzero(wrong)[0])
            raise MissionArraysError(f"{source}: tree_parents: parent {int(parents[i])} of node {i}"
                                     f" is not -1 or a node index below {len(parents)}")
    if "knots" in out:
        knots = out["knots"]
        if len(knots) < 2:
            raise MissionArraysError(f"{source}: knots: {len(knots)} knot(s), a trajectory needs"
                                     " at least 2")
        back = np.flatnonzero(np.diff(knots) < 0)
        if len(back):
            raise MissionArraysError(f"{source}: knots: not in time order (knot {back[0] + 1} at"
                                     f" {knots[back[0] + 1]:g} s is before knot {back[0]})")
        if len(out["waypoints"]) != len(knots):
            raise MissionArraysError(f"{source}: waypoints: {len(out['waypoints'])} rows, expected one"
                                     f" per knot ({len(knots)})")
    if "t" in out and len(out["t"]) == 0:
        raise MissionArraysError(f"{source}: t: no flight steps")
