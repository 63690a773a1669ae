"""The batch commands' fixed bounds, apart from the machinery they bound, so that the command
line's parser and help can state them without importing a mission or Dask."""

from __future__ import annotations

MAX_SEEDS = 100_000
"""Seeds per map a bench may have: every job is built (and its row kept) before any runs, so an
unbounded count (``--seeds 1e20``) would grow without end; 100,000 missions of a second each
are already more than a day on a small machine."""


CONNECT_TIMEOUT_S = 10.0
"""How long a client tries to reach the scheduler, and then waits for a first worker."""


SCHEDULER_HELP = (f"the Dask scheduler's address, tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786);"
                  f" given up on, in one line, if it does not answer as one within"
                  f" {CONNECT_TIMEOUT_S:g} s")
"""--scheduler's help, for every command that takes one (it says how long a scheduler is tried)."""
