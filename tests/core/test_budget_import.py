"""A planning budget is the search's: the KD-tree's import (scipy.spatial: 0.25 s warm, 0.9 s
from a fresh install's cold files) happens before the deadline starts. It used to happen in the
first nearest-neighbour query, inside the budget: a fresh install's first search had 0.1 s of a
1 s budget (61 samples). Checked in a fresh interpreter, where nothing has imported it."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import sys
from qnav_core.planning import solver
from qnav_core.planning import PlannerOptions, PlanningProblem
from qnav_core.world.free_spaces import free_spaces
from qnav_core.world.maps import parse_text
from qnav_core.world.margins import Margins

assert "scipy.spatial" not in sys.modules, "imported already: the test would prove nothing"
seen = []
real = solver.Deadline


def watched(options):
    seen.append("scipy.spatial" in sys.modules)
    return real(options)


solver.Deadline = watched
world = parse_text("boundary 0 0 0 10 10 3\\nblock 4 0 0 5 9 3 1 1 1\\n", "wall.txt")
problem = PlanningProblem.of(free_spaces(world, Margins.exact(0.25, 0.07)), (1, 1, 1), (9, 1, 1))
result = solver.solve(problem, PlannerOptions(seed=0, time_budget=None, max_iterations=300))
assert result.ok, result.message
print(seen)
"""


def test_the_kd_tree_is_imported_before_the_budget_starts():
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[True]"
