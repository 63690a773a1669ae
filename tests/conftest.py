"""Make the shared test helpers (``brute``, ``reference_paths``) importable from every test."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
