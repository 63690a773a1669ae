"""scripts/render_mission.py in a Python without bpy: one line saying how to get bpy or a Blender
binary, exit 2, whatever the arguments. Runs everywhere (CI included): bpy's import is made to
fail by a ``sitecustomize`` shim, whether or not this Python has bpy."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "render_mission.py"
SHIM = '''
import sys


class NoBpy:
    """Refuses bpy (and Blender's other modules) as a Python without them would."""

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("bpy", "mathutils", "bmesh", "gpu"):
            raise ImportError(f"No module named {name!r}")
        return None


sys.meta_path.insert(0, NoBpy())
'''


def without_bpy(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    shim = tmp_path / "shim"
    shim.mkdir(exist_ok=True)
    (shim / "sitecustomize.py").write_text(SHIM)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(shim), str(ROOT)])}
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=120, env=env, cwd=tmp_path)


@pytest.mark.parametrize("args", [
    pytest.param([], id="no-arguments"),
    pytest.param(["--out", "render"], id="default-map"),
    pytest.param([str(ROOT / "maps" / "window.txt"), "--iterations", "300", "--out", "render"],
                 id="a-map"),
    pytest.param(["--from-npz", "missing.npz", "--out", "render"], id="from-npz"),
    pytest.param(["--no-such-flag", "--out", "render"], id="a-bad-flag"),
])
def test_render_without_bpy_is_one_line_saying_how_to_get_it(tmp_path, args):
    done = without_bpy(tmp_path, *args)
    where = f"exit {done.returncode}, stderr:\n{done.stderr}"
    assert done.returncode == 2, where
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr, where
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("render_mission.py: error: "), where
    for needle in ('pip install "qnav[blender]"', "bpy==4.5", "3.11", "bpy==5.3", "3.13",
                   "blender -b --python scripts/render_mission.py --"):
        assert needle in lines[0], needle
    assert not (tmp_path / "render").exists()


def test_the_help_needs_no_bpy(tmp_path):
    done = without_bpy(tmp_path, "--help")
    assert done.returncode == 0 and "--from-npz" in done.stdout, done.stderr
