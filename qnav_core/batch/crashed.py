"""The result of a job whose worker died: its own module, so that the executors (local and Dask)
share it without importing each other."""

from __future__ import annotations

import signal
from dataclasses import dataclass


@dataclass(frozen=True)
class Crashed:
    """The result of a job whose worker process died before handing back a result: killed by
    ``signal`` (a number), or exited with ``exitcode`` (negative: minus the signal), or as the
    engine says in ``message`` (a cluster's task lost with its workers too often)."""

    signal: int | None = None
    exitcode: int | None = None
    message: str | None = None

    @classmethod
    def from_exitcode(cls, exitcode: int | None) -> Crashed:
        return cls(signal=-exitcode if exitcode is not None and exitcode < 0 else None,
                   exitcode=exitcode)

    def describe(self) -> str:
        """``worker died: SIGKILL``, or ``worker died: exit code 1``, or the engine's message."""
        if self.message is not None:
            return self.message
        if self.signal is not None:
            try:
                name = signal.Signals(self.signal).name
            except ValueError:
                name = f"signal {self.signal}"
            return f"worker died: {name}"
        return f"worker died: exit code {self.exitcode}"
