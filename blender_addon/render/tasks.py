"""Renders as tasks for the executor seam (``qnav_core.batch.executor``): the render script run
where the work runs (a local process or a Dask worker, with the bpy module or a Blender binary),
its inputs sent as bytes and its files handed back as bytes, so that a worker needs no file of
the client's. Tasks never raise: a failure is a result. This is the one place that starts
Blender for a render.

The module imports only the standard library and ``qnav_core`` (no bpy, no relative imports):
a Dask worker has qnav installed, but the add-on is no part of the wheel and is not on the path
of a worker started outside the checkout, so the executor is given them ``shipped``: sent as
code. A worker runs its own checkout's ``scripts/render_mission.py`` (``render_script``).
"""

from __future__ import annotations

import pickle
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from qnav_core.base.errors import QnavError

SCRIPT_NAME = "render_mission.py"


class Shipped:
    """A task function that pickles as its code, not as a name to import (see the module's
    docstring): its pickle is ``pickle.loads`` of a cloudpickle of the function by value, so that
    Dask, which pickles a whole task graph at once, sends it so too. Called, it is the function."""

    def __init__(self, fn: Callable[[dict], dict]):
        self.fn = fn

    def __call__(self, job: dict) -> dict:
        return self.fn(job)

    def __reduce__(self) -> tuple:
        import cloudpickle  # comes with Dask; only a cluster's client pickles a task

        module = sys.modules[__name__]
        if module.__name__ not in cloudpickle.list_registry_pickle_by_value():
            cloudpickle.register_pickle_by_value(module)
        return pickle.loads, (cloudpickle.dumps(self.fn),)


def shipped(fn: Callable[[dict], dict]) -> Shipped:
    """``fn`` (a task of this module) as the executor is to be given it: sent as code."""
    return Shipped(fn)


def render_command(blender: str | None) -> list[str]:
    """How a worker starts the render script: a Blender binary (headless, failing with the
    script), or this Python (the bpy module); the script's own arguments follow."""
    from qnav_core.base.resources import render_script

    if blender:
        return [blender, "-b", "--python-exit-code", "1", "--python", str(render_script()), "--"]
    return [sys.executable, str(render_script())]


def render_chunk(job: dict) -> dict:
    """One chunk of a video, where the work runs (a local process or a Dask worker): the
    mission's ``mission.npz`` bytes, the frames and the pictures' options (``to_argv``) in, the
    frames' PNG bytes out, so that the worker needs no file of the client's. Never raises: a
    failure is a result."""
    with tempfile.TemporaryDirectory(prefix="qnav-chunk-") as temp:
        npz, out = Path(temp) / "mission.npz", Path(temp) / "frames"
        npz.write_bytes(job["npz"])
        first, last = job["frames"]
        try:
            cmd = [*render_command(job.get("blender")), "--from-npz", str(npz), "--no-stills",
                   "--frame-images", "--frames", f"{first}-{last}", *job["args"], "--out", str(out)]
        except QnavError as err:
            return {"code": 2, "message": str(err), "frames": {}}
        done = subprocess.run(cmd, capture_output=True, text=True)
        frames = {p.name: p.read_bytes() for p in sorted(out.glob("frame_*.png"))}
        return {"code": done.returncode, "frames": frames,
                "message": last_line(done.stderr) or done.stderr.strip()[-500:]}


def last_line(log: str) -> str:
    """The render script's last line of its own (its outcome), without its name."""
    lines = [line for line in log.splitlines() if line.startswith(f"{SCRIPT_NAME}:")]
    return lines[-1].removeprefix(f"{SCRIPT_NAME}: ") if lines else ""


def render_mission_task(job: dict) -> dict:
    """One mission of ``render_batch.py``: ``render_mission.py MAP --seed N [extra]``.

    With ``job["shared_out"]`` the render writes straight into ``job["out"]`` (this machine's
    disk, or a file system every worker shares) with its log beside it. Otherwise the map's
    bytes come in the job, the render runs in a temporary folder and its files and log go back
    as bytes for the client to write."""
    t0 = time.perf_counter()
    if job["shared_out"]:
        args = [job["map"], "--seed", str(job["seed"]), "--out", job["out"], *job["extra"]]
        try:
            cmd = [*render_command(job["blender"]), *args]
            with open(job["out"] + ".log", "w") as log:
                code = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT).returncode
            text = Path(job["out"] + ".log").read_text(errors="replace")
        except (OSError, QnavError) as err:
            return {"code": 2, "seconds": time.perf_counter() - t0, "message": str(err)}
        return {"code": code, "seconds": time.perf_counter() - t0, "message": last_line(text)}
    return _render_elsewhere(job, t0)


def _render_elsewhere(job: dict, t0: float) -> dict:
    """``render_mission_task`` in a temporary folder: its files and log handed back as bytes."""
    with tempfile.TemporaryDirectory(prefix="qnav-render-") as temp:
        # The map under the name the client gave (relative to the render's working folder), so
        # that the report and the messages name it as the client does.
        given = Path(job["map"])
        name = given if not given.is_absolute() and ".." not in given.parts else Path(given.name)
        map_path, out = Path(temp) / "work" / name, Path(temp) / "out"
        map_path.parent.mkdir(parents=True, exist_ok=True)
        map_path.write_bytes(job["map_data"])
        args = [str(name), "--seed", str(job["seed"]), "--out", str(out), *job["extra"]]
        try:
            cmd = [*render_command(job["blender"]), *args]
        except QnavError as err:
            return {"code": 2, "seconds": time.perf_counter() - t0, "message": str(err)}
        done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, errors="replace", cwd=Path(temp) / "work")
        files = {p.name: p.read_bytes() for p in sorted(out.glob("*"))
                 if p.is_file() and not p.name.startswith(".")} if out.is_dir() else {}
        return {"code": done.returncode, "seconds": time.perf_counter() - t0,
                "message": last_line(done.stdout), "log": done.stdout, "files": files}
