"""Terminal output for the command line: a one-line progress bar on stderr.

Only the command line uses this; library code reports progress through a callback instead.
"""

from __future__ import annotations

import sys
from typing import TextIO


class ProgressBar:
    """``bar(fraction, text)`` redraws one line in place; silent when stderr is not a terminal
    (logs and CI get the final summary line only)."""

    def __init__(self, label: str, stream: TextIO | None = None, width: int = 24,
                 enabled: bool | None = None):
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self._drawn = 0

    def __call__(self, fraction: float, text: str = "") -> None:
        if not self.enabled:
            return
        fraction = min(max(fraction, 0.0), 1.0)
        filled = int(round(fraction * self.width))
        line = f"{self.label} [{'#' * filled}{'-' * (self.width - filled)}] {fraction:4.0%} {text}"
        self.stream.write("\r" + line.ljust(self._drawn))
        self.stream.flush()
        self._drawn = len(line)

    def close(self) -> None:
        """Erase the bar, leaving the line free for the summary."""
        if self.enabled and self._drawn:
            self.stream.write("\r" + " " * self._drawn + "\r")
            self.stream.flush()
            self._drawn = 0

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
