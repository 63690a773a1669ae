"""The command line: argparse from the settings, and the commands; the only place that prints or
exits. The top layer."""

from __future__ import annotations

import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """``qnav``: ``cli.commands.main``, imported only when there is a command to run, so that
    ``qnav --version`` answers before numpy loads."""
    if list(sys.argv[1:] if argv is None else argv) == ["--version"]:
        from .. import __version__

        print(f"qnav {__version__}")
        return 0
    from .commands import main as run

    return run(argv)


__all__ = ["main"]
