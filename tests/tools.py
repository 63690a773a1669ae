"""External programs the tests use (Blender, ffmpeg, Xvfb, Chromium): skipped where absent, except
under CI, which installs them (.ci/run), so there a missing one fails instead of skipping."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest


def needs_tool(name: str) -> str:
    """The program's path, or skip (fail under CI) without it."""
    path = shutil.which(name)
    if path is None:
        if os.environ.get("CI"):
            pytest.fail(f"{name} is not installed, but CI must have it (.ci/run installs it)")
        pytest.skip(f"{name} is not installed")
    return path


def needs_module(name: str):
    """The Python module, imported, or skip (fail under CI, whose test extra installs it)."""
    import importlib

    try:
        return importlib.import_module(name)
    except ImportError:
        if os.environ.get("CI"):
            pytest.fail(f"{name} is not importable, but CI must have it (the test extra)")
        pytest.skip(f"{name} is not installed")


def needs_browser() -> str:
    """Debian's chromium, the browser playwright drives here (its own browser download is not
    used), or skip (fail under CI, which installs it)."""
    return needs_tool("chromium")


BPY_VARIABLES = ("OCIO", "MATERIALX_SEARCH_PATH", "PXR_MTLX_STDLIB_SEARCH_PATHS",
                 "SYCL_UR_USE_LEVEL_ZERO_V2")
"""What importing the bpy module sets in the process's C-level environment (not in os.environ):
bpy 5.3 points OCIO at its own OpenColorIO 2.5 config, on which Debian's Blender 3.4 aborts."""


def subprocess_env(**extra: str) -> dict[str, str]:
    """An explicit environment for a subprocess (Blender, or Python with bpy): this process's
    os.environ without anything bpy sets, plus ``extra``. Without ``env=`` a child inherits the
    C-level environment, bpy's settings included."""
    env = {k: v for k, v in os.environ.items() if k not in BPY_VARIABLES}
    return {**env, **extra}


def decode_video(mp4, size: tuple[int, int]):
    """Every frame of a video as an (n, h, w, 3) uint8 array, decoded by ffmpeg; ``size`` is
    the (width, height) it must have (a frame of another size fails the reshape)."""
    import subprocess

    import numpy as np

    raw = subprocess.run([needs_tool("ffmpeg"), "-v", "error", "-i", str(mp4), "-f", "rawvideo",
                          "-pix_fmt", "rgb24", "-"], capture_output=True, check=True).stdout
    return np.frombuffer(raw, np.uint8).reshape(-1, size[1], size[0], 3)


def run_window_session(cmd: list[str], timeout: float, env: dict[str, str]):
    """Run a windowed Blender (under xvfb-run) in its own process group and, if it outlives
    ``timeout`` (s), kill the whole group: killing xvfb-run alone would leave Blender and Xvfb
    running. Returns the CompletedProcess (a timeout fails the test)."""
    import signal
    import subprocess

    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          env=env, start_new_session=True) as process:
        try:
            out, err = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            out, err = process.communicate()
            pytest.fail(f"the Blender session took over {timeout:.0f} s: {err[-1500:]}")
    return subprocess.CompletedProcess(cmd, process.returncode, out, err)


ROOT = Path(__file__).resolve().parents[1]


def window_session(session: Path, map_path: Path, out: Path, home: Path, *extra: str,
                   screen: str = "1024x768", events: bool = False,
                   timeout: float = 300) -> dict:
    """Run a session script in a windowed Blender on a virtual X screen (``blender
    --factory-startup [--enable-event-simulate] --python SESSION -- ROOT MAP OUT EXTRA...``,
    HOME at ``home``) and return the JSON it wrote to ``out``; fails the test with Blender's
    output when it wrote none."""
    import json

    cmd = [needs_tool("xvfb-run"), "-a", "-s", f"-screen 0 {screen}x24", needs_tool("blender"),
           "--factory-startup", *(["--enable-event-simulate"] if events else []),
           "--python", str(session), "--", str(ROOT), str(map_path), str(out), *extra]
    done = run_window_session(cmd, timeout, subprocess_env(HOME=str(home)))
    assert out.exists(), done.stdout[-2000:] + done.stderr[-2000:]
    return json.loads(out.read_text())


def run_memory_limited(code: str, megabytes: int, timeout: float = 120.0):
    """Run ``code`` in a fresh Python whose address space is capped at ``megabytes`` MB
    (``resource.setrlimit(RLIMIT_AS)``), so that a memory regression fails (MemoryError, a
    non-zero exit) instead of exhausting the machine. Returns the CompletedProcess."""
    import resource
    import subprocess
    import sys

    def limit() -> None:
        cap = megabytes * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit, env=subprocess_env())


def fill_disk(mount: Path) -> None:
    """Write zeros into ``mount`` (the ``full_disk`` fixture's tmpfs) until it is full."""
    with open(mount / "filler", "wb", buffering=0) as handle:
        try:
            while True:
                handle.write(b"\0" * 4096)
        except OSError:
            pass


def as_from_a_terminal() -> None:
    """A ``preexec_fn``: the child's Ctrl-C as a terminal's program has it (SIGINT's default
    action, nothing blocked), whatever the test run inherited: a shell starts background jobs
    with SIGINT ignored, and a Python started so never raises KeyboardInterrupt."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
