"""Shared test setup: helpers importable from every test, and repeatable property tests."""

import sys
from pathlib import Path

from hypothesis import settings

sys.path.insert(0, str(Path(__file__).resolve().parent))

# Every random thing is seeded: hypothesis draws the same examples on every run.
settings.register_profile("qnav", derandomize=True, database=None)
settings.load_profile("qnav")
