"""``qnav export``'s command-line side: every registered format's output flag and its options'
flags (derived from its settings dataclass, as the mission's are), and parsed arguments turned
into the typed ``ExportRequest``s that ``export.run`` orchestrates. No format is named here:
whatever ``EXPORTERS`` holds is offered."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..export import EXPORTERS, ExportRequest
from .arguments import add_settings, output_argument, settings_from_args


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    """Every format's output flag, then every format's own options (the help's order)."""
    for exporter in EXPORTERS.values():
        parser.add_argument(exporter.flag, metavar=exporter.metavar, help=exporter.help,
                            type=output_argument)
    for exporter in EXPORTERS.values():
        add_settings(parser, exporter.options)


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
        value = getattr(args, exporter.flag.lstrip("-").replace("-", "_"), None)
        if value:
            requests.append(ExportRequest(exporter, Path(value), options[name]))
    return requests
