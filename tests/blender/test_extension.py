"""The Blender extension: the manifest validates with Blender's own tool, and the built zip
installs into a fresh user directory, enables, and flies a mission with its bundled wheels."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import build_extension  # noqa: E402


def test_manifest_validates():
    tool = build_extension.blender_ext()
    done = subprocess.run([sys.executable, str(tool), "validate", str(ROOT)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def test_built_zip_installs_and_flies(tmp_path):
    out = tmp_path / "dist"
    assert build_extension.main(["--platforms", "linux-x64", "--out", str(out)]) == 0
    (zip_path,) = out.glob("qnav-*.zip")
    home = tmp_path / "home"
    home.mkdir()
    done = subprocess.run(
        [sys.executable, str(Path(__file__).with_name("install_extension.py")), str(zip_path),
         "window.txt"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path, env={**os.environ, "HOME": str(home)},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["module"] == "bl_ext.user_default.qnav"
    assert str(home) in result["qnav_core"]  # the core came from the extension's own wheel
    assert result["blocks"] == 4 and result["tree_edges"] > 100
    assert str(home) in result["map"]  # the bundled maps travel with the extension
