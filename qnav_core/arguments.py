"""Command-line arguments derived from the settings (``qnav_core.settings``), for the ``qnav``
commands and the scripts alike: the flags, their help (with the true default), their parsing and
their checks all come from the settings' fields, so that none is restated here."""

from __future__ import annotations

import argparse
import math
from typing import Any

from .errors import OptionsError
from .resources import default_map_path
from .settings import Setting, build, default_of, walk


def number(text: str) -> float:
    """A finite decimal number (scientific notation and a sign allowed)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive(text: str) -> float:
    """A finite number > 0."""
    value = number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def count(text: str) -> int:
    """A whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def _parser_for(spec: Setting):
    """The argparse ``type`` of one setting: its number kind, words and range, checked at once."""

    def parse(text: str) -> float | int | str:
        if text in spec.words:
            return text
        if spec.integer:
            try:
                value = int(text)
            except ValueError:
                raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        else:
            value = number(text)
        try:
            spec.check(value)
        except OptionsError as err:  # shown by argparse as the option's error
            raise argparse.ArgumentTypeError(str(err).split(": ", 1)[-1]) from None
        return value

    parse.__name__ = spec.name  # argparse names the type in its messages
    return parse


def help_text(spec: Setting, default: Any) -> str:
    """A setting's help with its true default (the dataclass field's)."""
    unit = f", {spec.unit}" if spec.unit and not isinstance(default, float) else ""
    unset = f", or none when --{spec.unset_by} is given" if spec.unset_by else ""
    return f"{spec.help}{unit} (default: {spec.default_help(default)}{unset})"


def add_settings(parser: argparse.ArgumentParser, cls: type, *, only: set[str] | None = None,
                 skip: set[str] = frozenset(), words: bool = True) -> None:
    """Add a flag for every setting of the tree ``cls`` (or just the names in ``only``).
    ``words=False`` refuses the settings' special words (``--margin auto`` where it means nothing).
    Every flag defaults to None: the settings tree supplies the true default (see
    :func:`settings_from_args`)."""
    for _, f, spec in walk(cls):
        if (only is not None and spec.name not in only) or spec.name in skip:
            continue
        if not words and spec.words:
            spec = Setting(**{**spec.__dict__, "words": ()})
        kwargs: dict[str, Any] = {"default": None, "help": help_text(spec, default_of(f)),
                                  "dest": spec.name}
        allowed = spec.allowed()
        if allowed is not None:
            kwargs["choices"] = allowed
        else:
            kwargs["type"] = _parser_for(spec)
            kwargs["metavar"] = spec.metavar or spec.name.upper()
        if spec.size > 1:
            kwargs["nargs"] = spec.size
            kwargs["metavar"] = spec.metavar or tuple(f"{spec.name.upper()}{i}" for i in range(spec.size))
        parser.add_argument(spec.flag, **kwargs)


def settings_from_args(cls: type, args: argparse.Namespace) -> Any:
    """The settings tree ``cls`` from parsed arguments: every flag given, the rest at default."""
    given = {spec.name: getattr(args, spec.name) for _, _, spec in walk(cls)
             if getattr(args, spec.name, None) is not None}
    for _, _, spec in walk(cls):
        if spec.unset_by and spec.name not in given and spec.unset_by in given:
            given[spec.name] = None
    return build(cls, given)


def add_map_argument(parser: argparse.ArgumentParser) -> None:
    """The optional positional MAP shared by every command that reads a map."""
    parser.add_argument(
        "map", nargs="?", default=None, metavar="MAP",
        help=f"map file, course text format or JSON world (default: {default_map_path().name})",
    )


def add_point_arguments(parser: argparse.ArgumentParser) -> None:
    """--start and --goal (the mission's points override the map's lines)."""
    parser.add_argument("--start", nargs=3, type=number, metavar=("X", "Y", "Z"),
                        help="start position in metres (default: the map's start line)")
    parser.add_argument("--goal", nargs=3, type=number, metavar=("X", "Y", "Z"),
                        help="goal position in metres (default: the map's goal line)")


def add_map_arguments(parser: argparse.ArgumentParser, *, auto_margin: bool = False,
                      positional: bool = True) -> None:
    """MAP, --start, --goal, --margin: shared by every command that reads a map (``positional``
    False: the command names its source itself, as ``qnav export`` does)."""
    from .mission import MissionOptions

    if positional:
        add_map_argument(parser)
    add_point_arguments(parser)
    add_settings(parser, MissionOptions, only={"margin"}, words=auto_margin)
    add_strict_argument(parser)


def add_strict_argument(parser: argparse.ArgumentParser) -> None:
    """--strict: what the map reader would fix with a note (unknown JSON keys, a block's corners
    out of order) is an error instead."""
    parser.add_argument("--strict", action="store_true",
                        help="refuse a map the reader would otherwise fix with a note (unknown"
                             " JSON keys, a block's corners out of order)")


def add_mission_arguments(parser: argparse.ArgumentParser, *, yaw: bool = True) -> None:
    """Every setting of a mission but the margin (``add_map_arguments`` has it); ``yaw=False``
    leaves ``--yaw`` to the caller (``qnav export`` gives it another meaning)."""
    from .mission import MissionOptions

    add_settings(parser, MissionOptions, skip={"margin"} | (set() if yaw else {"yaw"}))


def mission_options_from_args(args: argparse.Namespace) -> Any:
    """The ``MissionOptions`` of parsed mission arguments; OptionsError if they clash."""
    from .mission import MissionOptions

    return settings_from_args(MissionOptions, args)
