"""``qnav export``'s command-line side: every registered format's output flag and its options'
flags (derived from its settings dataclass, as the mission's are), every team format's flag
(``export.team.TEAM_FORMATS``: a folder for a team folder's files; a flag the single format has
too takes either), and parsed arguments turned into the typed ``ExportRequest``s that
``export.run`` orchestrates, or the ``TeamRequest``s of ``export.team``. No format is named
here: whatever the registries hold is offered."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..export import EXPORTERS, ExportRequest
from ..export.team import TEAM_FORMATS, TeamFormat, TeamRequest
from .arguments import add_settings, output_argument, settings_from_args

TEAM_METAVAR = "OUTDIR"


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    """Every format's output flag, every team format's, then every format's own options (the
    help's order)."""
    teams = {fmt.flag: fmt for fmt in TEAM_FORMATS.values()}
    for exporter in EXPORTERS.values():
        shared = teams.pop(exporter.flag, None)
        metavar = exporter.metavar if shared is None else f"{exporter.metavar}|{TEAM_METAVAR}"
        extra = "" if shared is None else (f"; for a team folder, a folder {TEAM_METAVAR}:"
                                           f" one file per drone")
        parser.add_argument(exporter.flag, metavar=metavar, help=exporter.help + extra,
                            type=output_argument)
    for fmt in teams.values():
        single = EXPORTERS[fmt.exporter]
        parser.add_argument(fmt.flag, metavar=TEAM_METAVAR, type=output_argument,
                            help=f"a team folder of qnav fly --team: write {single.metavar}"
                                 f" per drone (NAME{fmt.suffix}) and the swarm's files into"
                                 f" {TEAM_METAVAR}, with {single.flag}'s options")
    for exporter in EXPORTERS.values():
        add_settings(parser, exporter.options)


def _given(args: argparse.Namespace, flag: str) -> str | None:
    return getattr(args, flag.lstrip("-").replace("-", "_"), None)


def team_only_flags(args: argparse.Namespace) -> list[TeamFormat]:
    """The team formats given whose flag no single format has (``--crazyswarm``)."""
    singles = {exporter.flag for exporter in EXPORTERS.values()}
    return [fmt for fmt in TEAM_FORMATS.values()
            if fmt.flag not in singles and _given(args, fmt.flag)]


def single_only_flags(args: argparse.Namespace) -> list[str]:
    """The single formats' flags given that no team format has (``--crazyflie``)."""
    teams = {fmt.flag for fmt in TEAM_FORMATS.values()}
    return [e.flag for e in EXPORTERS.values() if e.flag not in teams and _given(args, e.flag)]


def team_requests(args: argparse.Namespace) -> list[TeamRequest]:
    """The team formats whose flag was given, each with its folder and its single format's
    options."""
    options = export_options(args)
    return [TeamRequest(fmt, Path(_given(args, fmt.flag)), options[fmt.exporter])
            for fmt in TEAM_FORMATS.values() if _given(args, fmt.flag)]


def export_options(args: argparse.Namespace) -> dict[str, Any]:
    """Every registered format's options by name (the flags given, the rest at default), the
    requested formats' and the others' alike: every format's hook prepares a map's flight."""
    return {name: settings_from_args(exporter.options, args)
            for name, exporter in EXPORTERS.items()}


def export_requests(args: argparse.Namespace) -> list[ExportRequest]:
    """The formats whose flag was given, in the registry's order, each with its file and options."""
    options = export_options(args)
    requests = []
    for name, exporter in EXPORTERS.items():
        value = _given(args, exporter.flag)
        if value:
            requests.append(ExportRequest(exporter, Path(value), options[name]))
    return requests
