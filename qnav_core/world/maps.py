"""Read and write qnav maps: the course text format and RotorPy/flightsim JSON worlds.

A map is an axis-aligned ``boundary`` box and cuboid ``block`` obstacles, optionally with the
mission's ``start`` and ``goal``. Coordinates are metres in the world frame (z up).

Text format, one statement a line, ``#`` starting a comment anywhere::

    boundary xmin ymin zmin xmax ymax zmax [r g b]     # exactly once, anywhere; colour ignored
    block    xmin ymin zmin xmax ymax zmax [r g b]     # colour 0-255, default grey
    start    x y z                                     # optional, at most once
    goal     x y z                                     # optional, at most once
    margin   m                                         # optional: inflation in metres

JSON format (RotorPy, UPenn flightsim)::

    {"bounds": {"extents": [xmin, xmax, ymin, ymax, zmin, zmax]},
     "blocks": [{"extents": [xmin, xmax, ymin, ymax, zmin, zmax], "color": [r, g, b]}],
     "start": [x, y, z], "goal": [x, y, z], "margin": m}      # colours 0-1; last three optional

Every malformed input raises :class:`MapError`, whose message names the file, the line and the
problem, so that the command line can print it as one line.
"""

from __future__ import annotations

import codecs
import json
import math
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..base.errors import MapError

DEFAULT_COLOR = (128.0, 128.0, 128.0)
"""Grey, 0-255, for blocks written without a colour."""

_BOX_NAMES = ("xmin", "ymin", "zmin", "xmax", "ymax", "zmax")

COORDINATE_LIMIT_M = 1e6
"""Largest coordinate (in absolute value) of a boundary, block, start or goal, metres: a world
1,000 km across, far beyond any quadrotor's range (the bundled city is 163 m), and small enough
that every difference and product of coordinates the planner forms stays finite."""

COORDINATE_RANGE_TEXT = "-1e6..1e6 m"
"""``COORDINATE_LIMIT_M`` as the messages state the range."""

MAX_MAP_BYTES = 64 * 1024 * 1024
"""Largest map file read, bytes (64 MiB): the 1,213-block city is 60 kB, so a map of a million
blocks, already beyond what the planner's broad phase is tuned for, is about 60 MB. Anything
larger is not a map (``/dev/zero``, a log, a disk image) and would only exhaust memory."""

_DECIMAL = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?", re.ASCII)
"""A decimal number in ASCII: an optional sign, digits with an optional fraction, an optional
exponent. Python's ``float`` also takes other scripts' digits, underscores and spaces."""

_NON_FINITE = re.compile(r"[+-]?(inf|infinity|nan)", re.ASCII | re.IGNORECASE)

SHOWN_CHARS = 40
"""Most characters of a refused token that a message repeats."""


def shown(token: str) -> str:
    """A token for a message: quoted, and cut to ``SHOWN_CHARS`` characters (then ``...``), so
    that a megabyte of garbage is not echoed whole."""
    if len(token) <= SHOWN_CHARS:
        return repr(token)
    return repr(token[:SHOWN_CHARS]) + "..."


def decimal(token: str) -> float:
    """``token`` as a finite number if it is an ASCII decimal number (see ``_DECIMAL``); else
    ValueError, whose message is the problem: ``'x' is not a number`` or ``'nan' is not a
    finite number``."""
    if _DECIMAL.fullmatch(token):
        value = float(token)
        if math.isfinite(value):
            return value
    elif not _NON_FINITE.fullmatch(token):
        raise ValueError(f"{shown(token)} is not a number")
    raise ValueError(f"{shown(token)} is not a finite number")


def _check_coordinates(values, source: str, line: int | None, what: str) -> None:
    """MapError, naming the line, for a coordinate beyond ``COORDINATE_LIMIT_M``."""
    for value in values:
        if abs(value) > COORDINATE_LIMIT_M:
            raise MapError(source, line, f"{what}: {value:g} is outside {COORDINATE_RANGE_TEXT}")


@dataclass(frozen=True, eq=False)
class Map:
    """A parsed map. Boxes are rows ``(xmin, ymin, zmin, xmax, ymax, zmax)`` in metres.

    ``colors`` are 0-255 floats, one row per block. ``block_lines`` remembers where each block
    was written (1-based line numbers, 0 where unknown) so that later messages can point at it;
    it is bookkeeping, not part of equality. ``margin`` is the inflation a JSON world asked for,
    or None.
    """

    boundary: np.ndarray
    blocks: np.ndarray
    colors: np.ndarray
    start: np.ndarray | None = None
    goal: np.ndarray | None = None
    margin: float | None = None
    source: str = "<map>"
    block_lines: tuple[int, ...] = field(default=())
    notes: tuple[str, ...] = field(default=())
    """What the reader did on the author's behalf (keys it left out, corners it reordered), each
    ``FILE:LINE: what``; bookkeeping, not part of equality. ``read_map(strict=True)`` refuses
    instead."""

    def __post_init__(self) -> None:
        for name in ("boundary", "blocks", "colors", "start", "goal"):
            value = getattr(self, name)
            if value is not None:
                array = np.array(value, dtype=float)
                array.setflags(write=False)
                object.__setattr__(self, name, array)
        if self.blocks.size == 0:
            object.__setattr__(self, "blocks", _frozen(np.zeros((0, 6))))
            object.__setattr__(self, "colors", _frozen(np.zeros((0, 3))))
        if len(self.block_lines) != len(self.blocks):
            object.__setattr__(self, "block_lines", (0,) * len(self.blocks))

    @property
    def n_blocks(self) -> int:
        return len(self.blocks)

    def block_label(self, index: int) -> str:
        """Name a block for messages: its index and, when known, the line it came from."""
        line = self.block_lines[index] if index < len(self.block_lines) else 0
        return f"block {index}" + (f" (line {line})" if line else "")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Map):
            return NotImplemented
        return (
            np.array_equal(self.boundary, other.boundary)
            and np.array_equal(self.blocks, other.blocks)
            # Colours pass through a 0-1 scale in JSON: equal to well under 1e-9 of a unit.
            and self.colors.shape == other.colors.shape
            and bool(np.allclose(self.colors, other.colors, rtol=0.0, atol=1e-9))
            and _optional_equal(self.start, other.start)
            and _optional_equal(self.goal, other.goal)
            and self.margin == other.margin
        )

    __hash__ = None  # type: ignore[assignment]

    def with_mission(self, start=None, goal=None) -> Map:
        """A copy with start and/or goal replaced (None keeps the map's own)."""
        return Map(
            boundary=self.boundary,
            blocks=self.blocks,
            colors=self.colors,
            start=self.start if start is None else np.asarray(start, dtype=float),
            goal=self.goal if goal is None else np.asarray(goal, dtype=float),
            margin=self.margin,
            source=self.source,
            block_lines=self.block_lines,
            notes=self.notes,
        )


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _optional_equal(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return np.array_equal(a, b)


# ----------------------------------------------------------------------------------- reading


def read_map(path: str | Path, *, strict: bool = False) -> Map:
    """Read a map file, text or JSON (chosen by a ``.json`` suffix or a leading ``{``).
    ``strict``: what would be a note (unknown JSON keys, a block's corners out of order) is an
    error instead."""
    return MapFile.read(path).parse(strict=strict)


@dataclass(frozen=True)
class MapFile:
    """A map file's bytes and its name as given: read where the file is (a cluster's client),
    parsed where the work runs (a worker that cannot see the file), with the same messages."""

    source: str
    data: bytes

    @classmethod
    def read(cls, path: str | Path) -> MapFile:
        """The file's bytes (a regular file of at most ``MAX_MAP_BYTES``; MapError if not)."""
        if isinstance(path, str) and path == "":  # Path("") would be the current folder
            raise MapError("''", None, "empty map path")
        source = str(path)
        return cls(source, _read_bytes(Path(path), source))

    def parse(self, *, strict: bool = False) -> Map:
        """The map, text or JSON (chosen by a ``.json`` suffix or a leading ``{``)."""
        text = _decode(self.data, self.source)
        if self.source.lower().endswith(".json") or text.lstrip().startswith("{"):
            return parse_json(text, self.source, strict=strict)
        return parse_text(text, self.source, strict=strict)


_FILE_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _refuse_irregular(mode: int, size: int, source: str) -> None:
    """MapError unless ``mode`` is a regular file's of at most ``MAX_MAP_BYTES``: a FIFO would
    block the reader forever, a device would feed it until memory runs out."""
    if not stat.S_ISREG(mode):
        kind = next((name for test, name in _FILE_KINDS if test(mode)), None)
        raise MapError(source, None, f"is {kind}, not a map file" if kind
                       else "is not a regular file, so not a map file")
    if size > MAX_MAP_BYTES:
        raise MapError(source, None, f"{size:,} bytes, more than the {MAX_MAP_BYTES:,} a map"
                                     " file may have")


def _read_bytes(path: Path, source: str) -> bytes:
    """The file's bytes: only a regular file (checked by ``os.stat`` before opening, and on the
    open file again, opened without blocking in case it was swapped for a FIFO meanwhile), and
    at most ``MAX_MAP_BYTES`` of it (read at most one byte more: a file can grow)."""
    try:
        info = os.stat(path)
        _refuse_irregular(info.st_mode, info.st_size, source)
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
        with os.fdopen(fd, "rb") as handle:
            info = os.fstat(handle.fileno())
            _refuse_irregular(info.st_mode, info.st_size, source)
            data = handle.read(MAX_MAP_BYTES + 1)
    except FileNotFoundError:
        raise MapError(source, None, "no such file") from None
    except IsADirectoryError:
        raise MapError(source, None, "is a directory, not a map file") from None
    except OSError as err:
        raise MapError(source, None, f"cannot read: {err.strerror or err}") from None
    if len(data) > MAX_MAP_BYTES:
        raise MapError(source, None, f"more than the {MAX_MAP_BYTES:,} bytes a map file may have")
    return data


_BOMS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"),
         (codecs.BOM_UTF16_LE, "utf-16"), (codecs.BOM_UTF16_BE, "utf-16"))
"""Byte-order marks of the encodings read besides UTF-8 (UTF-32's first: its LE mark begins
with UTF-16's)."""


def _decode(data: bytes, source: str) -> str:
    """The file's text with ``\n`` line ends: UTF-8 (with or without a BOM), UTF-16 or UTF-32
    with a BOM; CRLF and classic Mac CR-only line ends alike. Anything else is a MapError that
    names the encoding where it can tell (UTF-16 without a BOM) and the line."""
    encoding = next((name for bom, name in _BOMS if data.startswith(bom)), None)
    if encoding is not None:
        try:
            text = data.decode(encoding)
        except UnicodeDecodeError as err:
            raise MapError(source, None, f"not a text file (invalid {encoding.upper()} at byte"
                                         f" {err.start})") from None
        if "\x00" in text:
            line = _line_ends(text[: text.index("\x00")]).count("\n") + 1
            raise MapError(source, line, "not a text file (contains NUL characters)")
        return _line_ends(text)
    if b"\x00" in data:
        guess = _bomless_utf16(data)
        line = _line_ends(data[: data.index(b"\x00")].decode("latin-1")).count("\n") + 1
        if guess:
            raise MapError(source, None, f"{guess} without a byte-order mark: save it as UTF-8"
                                         " (or UTF-16 with a BOM)")
        raise MapError(source, line, "not a text file (contains NUL bytes)")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = _line_ends(data[: err.start].decode("latin-1")).count("\n") + 1
        raise MapError(source, line, "not a text file (invalid UTF-8)") from None
    return _line_ends(text)


def _line_ends(text: str) -> str:
    """CRLF and lone CR (classic Mac) line ends as ``\n``."""
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _bomless_utf16(data: bytes) -> str | None:
    """"UTF-16LE" or "UTF-16BE" if the NUL bytes are every other byte (ASCII text in UTF-16
    without a BOM), else None."""
    head = data[:4096]
    if len(head) < 4 or len(head) % 2:
        return None
    if head[1::2].count(0) == len(head) // 2 and 0 not in head[0::2]:
        return "UTF-16LE"
    if head[0::2].count(0) == len(head) // 2 and 0 not in head[1::2]:
        return "UTF-16BE"
    return None


def _number(token: str, source: str, line: int, what: str) -> float:
    try:
        return decimal(token)
    except ValueError as err:
        raise MapError(source, line, f"{what}: {err}") from None


@dataclass
class _Notes:
    """What the reader does on the author's behalf, said as notes (or, ``strict``, refused)."""

    source: str
    strict: bool = False
    lines: list[str] = field(default_factory=list)

    def add(self, line: int | None, problem: str) -> None:
        if self.strict:
            raise MapError(self.source, line, f"{problem} (refused by --strict)")
        where = f"{self.source}:{line}" if line is not None else self.source
        self.lines.append(f"{where}: {problem}")


def _corners_in_order(box: list[float], notes: _Notes, line: int | None, what: str) -> list[float]:
    """A block is defined by two opposite corners: one given out of order on an axis (min > max)
    is the box they span, with a note naming the line."""
    swapped = [axis for axis in range(3) if box[axis] > box[axis + 3]]
    if not swapped:
        return box
    fixed = list(box)
    for axis in swapped:
        fixed[axis], fixed[axis + 3] = box[axis + 3], box[axis]
    axes = ", ".join(f"{_BOX_NAMES[a]} {box[a]:g} > {_BOX_NAMES[a + 3]} {box[a + 3]:g}" for a in swapped)
    notes.add(line, f"{what}: {axes}: read as the box its two corners span")
    return fixed


def _check_box(box: list[float], source: str, line: int | None, what: str) -> None:
    for axis in range(3):
        lo, hi = box[axis], box[axis + 3]
        if lo > hi:
            raise MapError(
                source,
                line,
                f"{what}: {_BOX_NAMES[axis]} {lo:g} > {_BOX_NAMES[axis + 3]} {hi:g}",
            )
        if lo == hi:
            raise MapError(
                source,
                line,
                f"{what} has zero volume: {_BOX_NAMES[axis]} == {_BOX_NAMES[axis + 3]} == {lo:g}",
            )


def _check_color(rgb: list[float], scale: float, source: str, line: int | None, what: str):
    for value in rgb:
        if not 0.0 <= value <= scale:
            raise MapError(source, line, f"{what}: colour {value:g} out of range 0-{scale:g}")


@dataclass
class _TextStatements:
    """What a text map's lines said so far, and the line each statement came from (for the
    messages about a second one)."""

    source: str
    notes: _Notes
    boundary: list[float] | None = None
    boundary_line: int = 0
    points: dict[str, tuple[list[float], int]] = field(default_factory=dict)
    blocks: list[list[float]] = field(default_factory=list)
    colors: list[list[float]] = field(default_factory=list)
    lines: list[int] = field(default_factory=list)
    margin: float | None = None
    margin_line: int = 0


def _text_rows(text: str) -> list[str]:
    """The text's lines, split on "\\n" only (not every Unicode line break) so that line
    numbers match what editors show."""
    rows = text.removeprefix("\ufeff").split("\n")
    if rows[-1] == "":
        rows.pop()
    return rows


def _text_margin(st: _TextStatements, keyword: str, args: list[str], line: int) -> None:
    """``margin m``: at most once, a number of metres, not negative."""
    if len(args) != 1:
        raise MapError(st.source, line, f"margin needs 1 number (metres), got {len(args)}")
    if st.margin_line:
        raise MapError(st.source, line, f"second margin line (the first is on line {st.margin_line})")
    st.margin, st.margin_line = _number(args[0], st.source, line, "margin"), line
    if st.margin < 0:
        raise MapError(st.source, line, f"margin: {st.margin:g} is negative")


def _text_point(st: _TextStatements, keyword: str, args: list[str], line: int) -> None:
    """``start x y z`` / ``goal x y z``: at most once each."""
    if len(args) != 3:
        raise MapError(st.source, line, f"{keyword} needs 3 numbers (x y z), got {len(args)}")
    if keyword in st.points:
        raise MapError(
            st.source, line, f"second {keyword} line (the first is on line {st.points[keyword][1]})"
        )
    xyz = [_number(a, st.source, line, keyword) for a in args]
    _check_coordinates(xyz, st.source, line, keyword)
    st.points[keyword] = (xyz, line)


def _text_box(source: str, keyword: str, args: list[str], line: int,
              notes: _Notes | None = None) -> tuple[list[float], list[float]]:
    """The box and the optional colour of a ``boundary`` or ``block`` line, checked; the colour
    is ``[]`` when the line gives none. With ``notes`` (blocks), corners out of order are put in
    order with a note."""
    if len(args) not in (6, 9):
        raise MapError(
            source,
            line,
            f"{keyword} needs 6 numbers (xmin ymin zmin xmax ymax zmax) and an optional"
            f" r g b, got {len(args)}",
        )
    values = [_number(a, source, line, keyword) for a in args]
    box, rgb = values[:6], values[6:]
    _check_coordinates(box, source, line, keyword)
    if notes is not None:
        box = _corners_in_order(box, notes, line, keyword)
    _check_box(box, source, line, keyword)
    if rgb:
        _check_color(rgb, 255.0, source, line, keyword)
    return box, rgb


def _text_boundary(st: _TextStatements, keyword: str, args: list[str], line: int) -> None:
    """``boundary ...``: exactly once (its colour is ignored)."""
    box, _ = _text_box(st.source, keyword, args, line)
    if st.boundary is not None:
        raise MapError(
            st.source, line, f"second boundary line (the first is on line {st.boundary_line})"
        )
    st.boundary, st.boundary_line = box, line


def _text_block(st: _TextStatements, keyword: str, args: list[str], line: int) -> None:
    """``block ...``: any number, grey unless coloured."""
    box, rgb = _text_box(st.source, keyword, args, line, st.notes)
    st.blocks.append(box)
    st.colors.append(rgb or list(DEFAULT_COLOR))
    st.lines.append(line)


_TEXT_HANDLERS = {
    "boundary": _text_boundary,
    "block": _text_block,
    "start": _text_point,
    "goal": _text_point,
    "margin": _text_margin,
}
"""One handler per keyword of the text format, called with the statements so far, the keyword,
its arguments and the line number."""

_KEYWORDS = tuple(_TEXT_HANDLERS)
"""The keywords, in the order the message about an unknown one lists them."""


def _text_map(st: _TextStatements, n_lines: int) -> Map:
    """The map the statements describe, once every line is read; refuses an empty map and one
    without a boundary."""
    if n_lines == 0 or (st.boundary is None and not st.blocks and not st.points):
        raise MapError(st.source, max(n_lines, 1), "empty map: no boundary and no blocks")
    if st.boundary is None:
        raise MapError(st.source, n_lines, f"no boundary line in {n_lines} lines (exactly one needed)")
    return Map(
        boundary=np.array(st.boundary),
        blocks=np.array(st.blocks).reshape(-1, 6),
        colors=np.array(st.colors).reshape(-1, 3),
        start=np.array(st.points["start"][0]) if "start" in st.points else None,
        goal=np.array(st.points["goal"][0]) if "goal" in st.points else None,
        margin=st.margin,
        source=st.source,
        block_lines=tuple(st.lines),
        notes=tuple(st.notes.lines),
    )


def parse_text(text: str, source: str = "<text>", *, strict: bool = False) -> Map:
    """Parse the course text format; see the module docstring (``strict``: see ``read_map``)."""
    statements = _TextStatements(source, _Notes(source, strict))
    rows = _text_rows(text)
    for n_line, raw in enumerate(rows, start=1):
        words = raw.split("#", 1)[0].split()
        if not words:
            continue
        keyword, args = words[0].lower(), words[1:]
        handler = _TEXT_HANDLERS.get(keyword)
        if handler is None:
            raise MapError(
                source,
                n_line,
                f"unknown keyword {words[0]!r} (expected one of: {', '.join(_KEYWORDS)})",
            )
        handler(statements, keyword, args, n_line)
    return _text_map(statements, len(rows))


def _json_numbers(value, count: int, source: str, where: str) -> list[float]:
    if not isinstance(value, list) or len(value) != count:
        raise MapError(source, None, f"{where}: expected a list of {count} numbers")
    out = []
    for item in value:
        number = None
        if isinstance(item, (int, float)) and not isinstance(item, bool):
            try:
                number = float(item)
            except OverflowError:
                number = None
        if number is None or not math.isfinite(number):
            text = str(item)
            text = text if len(text) <= SHOWN_CHARS else text[:SHOWN_CHARS] + "..."
            raise MapError(source, None, f"{where}: {text} is not a finite number")
        out.append(number)
    return out


def _extents_to_box(extents: list[float]) -> list[float]:
    xmin, xmax, ymin, ymax, zmin, zmax = extents
    return [xmin, ymin, zmin, xmax, ymax, zmax]


_JSON_KEYS = ("bounds", "blocks", "start", "goal", "margin")
"""Top-level keys of a JSON world that qnav reads. Others (each author's own: a resolution,
expected results, notes) are left out of the world with one note listing them."""

_JSON_BLOCK_KEYS = ("extents", "color")
"""Keys of a JSON block that qnav reads (others: left out, with a note)."""


def _no_duplicates(pairs: list[tuple[str, object]]) -> dict:
    """``json.loads``' object hook: a key given twice in one object is an error, not the last
    one silently winning."""
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


class _DuplicateKey(Exception):
    pass


class _LongInteger(float):
    """A JSON integer too long for a float: infinite (so refused as not finite), keeping the
    start of its digits for the message."""

    def __new__(cls, digits: str) -> _LongInteger:
        number = super().__new__(cls, math.inf)
        number.digits = digits[: SHOWN_CHARS + 1]
        return number

    def __str__(self) -> str:
        return self.digits


def _json_int(digits: str) -> int | float:
    """``json.loads``' integer hook: Python refuses to convert more than 4,300 digits (a
    ValueError that is not a JSON error), and 400 digits are beyond every float already."""
    return int(digits) if len(digits) <= 400 else _LongInteger(digits)


def _json_object(text: str, source: str) -> dict:
    """The decoded JSON world, refused unless it is an object; syntax errors carry JSON's own
    line number."""
    if not text.strip():
        raise MapError(source, 1, "empty map: no boundary and no blocks")
    try:
        data = json.loads(text, parse_constant=lambda c: float(c), parse_int=_json_int,
                          object_pairs_hook=_no_duplicates)
    except _DuplicateKey as err:
        raise MapError(source, None, f"duplicate key {err.args[0]!r} in the JSON world") from None
    except json.JSONDecodeError as err:
        raise MapError(source, err.lineno, f"invalid JSON: {err.msg} (column {err.colno})") from None
    except RecursionError:
        raise MapError(source, None, "invalid JSON: nested too deeply") from None
    if not isinstance(data, dict):
        raise MapError(source, 1, "a JSON world must be an object with 'bounds' and 'blocks'")
    return data


def _json_unknown_keys(data: dict, notes: _Notes) -> None:
    """Top-level keys qnav does not read, and block keys it does not read: one note each."""
    unknown = sorted(set(data) - set(_JSON_KEYS))
    if unknown:
        notes.add(None, f"left out of the world: key{'s' if len(unknown) > 1 else ''}"
                  f" {', '.join(map(repr, unknown))} (qnav reads {', '.join(_JSON_KEYS)})")
    blocks = data.get("blocks")
    if not isinstance(blocks, list):
        return
    counts: dict[str, int] = {}
    for item in blocks:
        if isinstance(item, dict):
            for key in set(item) - set(_JSON_BLOCK_KEYS):
                counts[key] = counts.get(key, 0) + 1
    if counts:
        listed = ", ".join(f"{key!r} (in {n} block{'s' if n > 1 else ''})"
                           for key, n in sorted(counts.items()))
        notes.add(None, f"left out of the blocks: {listed} (qnav reads extents, color)")


def _json_bounds(data: dict, source: str) -> list[float]:
    """The ``bounds`` section: the boundary box, which every world needs."""
    bounds = data.get("bounds")
    if not isinstance(bounds, dict) or "extents" not in bounds:
        raise MapError(source, None, "no 'bounds': {'extents': [...]} in the JSON world")
    boundary = _extents_to_box(_json_numbers(bounds["extents"], 6, source, "bounds.extents"))
    _check_coordinates(boundary, source, None, "bounds.extents")
    _check_box(boundary, source, None, "bounds.extents")
    return boundary


def _json_block(item, where: str, notes: _Notes) -> tuple[list[float], list[float]]:
    """One entry of ``blocks``: its box (corners put in order) and its colour, scaled from 0-1
    to 0-255."""
    source = notes.source
    if not isinstance(item, dict) or "extents" not in item:
        raise MapError(source, None, f"{where}: expected an object with 'extents'")
    box = _extents_to_box(_json_numbers(item["extents"], 6, source, f"{where}.extents"))
    _check_coordinates(box, source, None, f"{where}.extents")
    box = _corners_in_order(box, notes, None, f"{where}.extents")
    _check_box(box, source, None, f"{where}.extents")
    if "color" not in item:
        return box, list(DEFAULT_COLOR)
    rgb = _json_numbers(item["color"], 3, source, f"{where}.color")
    _check_color(rgb, 1.0, source, None, f"{where}.color")
    return box, [c * 255.0 for c in rgb]


def _json_blocks(data: dict, notes: _Notes) -> tuple[list[list[float]], list[list[float]]]:
    """The ``blocks`` section (optional): the boxes and their colours."""
    raw_blocks = data.get("blocks", [])
    if not isinstance(raw_blocks, list):
        raise MapError(notes.source, None, "'blocks' must be a list")
    blocks, colors = [], []
    for i, item in enumerate(raw_blocks):
        box, rgb = _json_block(item, f"blocks[{i}]", notes)
        blocks.append(box)
        colors.append(rgb)
    return blocks, colors


def _json_points(data: dict, source: str) -> dict[str, np.ndarray]:
    """The optional ``start`` and ``goal`` sections, by name."""
    points = {}
    for key in ("start", "goal"):
        if key in data:
            xyz = _json_numbers(data[key], 3, source, key)
            _check_coordinates(xyz, source, None, key)
            points[key] = np.array(xyz)
    return points


def _json_margin(data: dict, source: str) -> float | None:
    """The optional ``margin`` section: metres, not negative."""
    margin = data.get("margin")
    if margin is not None:
        margin = _json_numbers([margin], 1, source, "margin")[0]
        if margin < 0:
            raise MapError(source, None, f"margin: {margin:g} is negative")
    return margin


def parse_json(text: str, source: str = "<json>", *, strict: bool = False) -> Map:
    """Parse a RotorPy/flightsim JSON world; see the module docstring (``strict``: see
    ``read_map``).

    Syntax errors carry JSON's own line number; problems of content name the offending key
    (e.g. ``blocks[3].extents``), since the standard decoder does not keep positions.
    """
    notes = _Notes(source, strict)
    data = _json_object(text, source)
    _json_unknown_keys(data, notes)
    boundary = _json_bounds(data, source)
    blocks, colors = _json_blocks(data, notes)
    points = _json_points(data, source)
    margin = _json_margin(data, source)
    return Map(
        boundary=np.array(boundary),
        blocks=np.array(blocks).reshape(-1, 6),
        colors=np.array(colors).reshape(-1, 3),
        start=points.get("start"),
        goal=points.get("goal"),
        margin=margin,
        source=source,
        notes=tuple(notes.lines),
    )


# ----------------------------------------------------------------------------------- writing


def _fmt(values) -> str:
    # repr() of a float is the shortest string that reads back to the same float.
    return " ".join(repr(float(v)) for v in values)


def to_text(m: Map) -> str:
    """The map in the course text format; ``parse_text(to_text(m)) == m``."""
    out = ["# qnav map", f"boundary {_fmt(m.boundary)}"]
    for box, rgb in zip(m.blocks, m.colors):
        out.append(f"block {_fmt(box)} {_fmt(rgb)}")
    if m.start is not None:
        out.append(f"start {_fmt(m.start)}")
    if m.goal is not None:
        out.append(f"goal {_fmt(m.goal)}")
    if m.margin is not None:
        out.append(f"margin {_fmt([m.margin])}")
    return "\n".join(out) + "\n"


def _box_to_extents(box) -> list[float]:
    xmin, ymin, zmin, xmax, ymax, zmax = (float(v) for v in box)
    return [xmin, xmax, ymin, ymax, zmin, zmax]


def to_json(m: Map) -> str:
    """The map as a RotorPy/flightsim JSON world; ``parse_json(to_json(m)) == m``."""
    data: dict = {
        "bounds": {"extents": _box_to_extents(m.boundary)},
        "blocks": [
            {"extents": _box_to_extents(box), "color": [float(c) / 255.0 for c in rgb]}
            for box, rgb in zip(m.blocks, m.colors)
        ],
    }
    if m.start is not None:
        data["start"] = [float(v) for v in m.start]
    if m.goal is not None:
        data["goal"] = [float(v) for v in m.goal]
    if m.margin is not None:
        data["margin"] = float(m.margin)
    return json.dumps(data, indent=1) + "\n"


def write_map(m: Map, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write ``m`` as JSON (``.json`` suffix) or text; refuses to replace a file unless asked."""
    path = Path(path)
    text = to_json(m) if path.suffix.lower() == ".json" else to_text(m)
    with open(path, "w" if overwrite else "x", encoding="utf-8") as handle:
        handle.write(text)
    return path
