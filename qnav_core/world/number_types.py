"""argparse types for the numbers users type, by the map files' own rules (ASCII decimals,
coordinates within the maps' limit): shared by the command line and the exporters' options."""

from __future__ import annotations

import argparse
import re

from .maps import COORDINATE_LIMIT_M, COORDINATE_RANGE_TEXT, SHOWN_CHARS, decimal, shown

_WHOLE = re.compile(r"[+-]?\d+", re.ASCII)


def number(text: str) -> float:
    """A finite decimal number in ASCII: an optional sign, digits with an optional fraction, an
    optional exponent (Python's ``float`` would also take ``١``, ``１``, ``1_0`` and spaces)."""
    try:
        return decimal(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def whole_number(text: str) -> int:
    """A whole number in ASCII digits, with an optional sign (``int`` would take other scripts'
    digits and underscores too)."""
    if not _WHOLE.fullmatch(text):
        raise argparse.ArgumentTypeError(f"{shown(text)} is not a whole number")
    try:
        return int(text)
    except ValueError:  # more digits than Python converts (4,300)
        raise argparse.ArgumentTypeError(f"{shown(text)} has too many digits") from None


def _cut(text: str) -> str:
    """A valid but perhaps enormous token (a million zeros) as a message repeats it."""
    return text if len(text) <= SHOWN_CHARS else text[:SHOWN_CHARS] + "..."


def positive(text: str) -> float:
    """A finite number > 0."""
    value = number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {_cut(text)}")
    return value


def count(text: str) -> int:
    """A whole number >= 1."""
    value = whole_number(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {_cut(text)}")
    return value


def coordinate(text: str) -> float:
    """A coordinate in metres: a number within ``maps.COORDINATE_LIMIT_M`` (the limit map files
    have)."""
    value = number(text)
    if abs(value) > COORDINATE_LIMIT_M:
        raise argparse.ArgumentTypeError(f"{value:g} is outside {COORDINATE_RANGE_TEXT}")
    return value
