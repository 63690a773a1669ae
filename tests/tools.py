"""External programs the tests use (Blender, ffmpeg, Xvfb): skipped where absent, except under CI,
which installs them (.ci/run), so there a missing one fails instead of skipping."""

from __future__ import annotations

import os
import shutil

import pytest


def needs_tool(name: str) -> str:
    """The program's path, or skip (fail under CI) without it."""
    path = shutil.which(name)
    if path is None:
        if os.environ.get("CI"):
            pytest.fail(f"{name} is not installed, but CI must have it (.ci/run installs it)")
        pytest.skip(f"{name} is not installed")
    return path
