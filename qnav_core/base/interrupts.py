"""SIGTERM as an interrupt: raised in the main thread like Ctrl-C's KeyboardInterrupt, so that
every ``finally`` runs (unfinished outputs removed, finished bench rows kept). One handler for
the command line and the bench."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the process that installed ``sigterm_interrupts``."""


def interrupting_signal(err: KeyboardInterrupt) -> int:
    """The signal an interrupt stands for: SIGTERM for ``Terminated``, SIGINT (Ctrl-C) otherwise."""
    return signal.SIGTERM if isinstance(err, Terminated) else signal.SIGINT


@contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """Within the block SIGTERM raises ``Terminated`` in this process (never in a forked child,
    which keeps the handler until it sets its own); the previous handler comes back after. Off
    the main thread, where Python cannot set handlers, nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    main = os.getpid()

    def interrupt(signum, frame) -> None:
        if os.getpid() == main:
            raise Terminated

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
