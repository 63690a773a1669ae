"""What a user's install has and the benchmarks' child processes must have too: byte-code.

pip compiles an installed package's byte-code (``.pyc``) at install time, and Python caches a
source checkout's own on first import. A machine that sets ``PYTHONDONTWRITEBYTECODE`` (this
project's do), in a venv made by ``uv pip install`` (which compiles nothing unless asked), has
neither: every process compiles numba, scipy and qnav from source. That is measured here: numba's
import 0.97 s instead of 0.22 s, the compiled planners' first load 0.85 s instead of 0.45 s. The
benchmarks that time whole processes run them in a user's environment (``child_env``) and say
when the venv lacks byte-code (``bytecode_warning``).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path


def child_env(**extra: str) -> dict[str, str]:
    """This process's environment for a timed child, without ``PYTHONDONTWRITEBYTECODE``."""
    env = {**os.environ, **extra}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def bytecode_warning(packages: tuple[str, ...] = ("numpy", "scipy", "numba")) -> str | None:
    """A line naming the installed packages of this venv that have no byte-code, if any."""
    missing = []
    for name in packages:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            continue
        if not any(Path(spec.origin).parent.rglob("*.pyc")):
            missing.append(name)
    if not missing:
        return None
    return (f"note: {', '.join(missing)} in this venv have no byte-code (unlike a pip install):"
            " imports compile from source and are timed slow; run"
            " `python -m compileall -q -j 0 <venv>/lib` first")
