"""The command line: argparse from the settings, and the commands; the only place that prints or
exits. The top layer."""

from .main import main

__all__ = ["main"]
