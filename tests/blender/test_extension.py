"""The Blender extension: the manifest validates with Blender's own tool, and the built zip
(scipy, numba and llvmlite wheels for Python 3.11 and 3.13, so one zip for Blender 4.2 to 5.x)
installs into a fresh user directory of the running bpy (4.5 with Python 3.11, 5.3 with 3.13),
enables, flies a mission with Plan & Fly and its bundled wheels, and its numba loads the compiled
flight's kernel on this Python's numpy."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from tools import subprocess_env

pytest.importorskip("bpy")

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import build_extension  # noqa: E402


def test_manifest_validates():
    tool = build_extension.blender_ext()
    done = subprocess.run([sys.executable, str(tool), "validate", str(ROOT)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def built_manifest(zip_path: Path) -> tuple[dict, set[str]]:
    """The manifest inside a built zip, and the zip's file names."""
    with zipfile.ZipFile(zip_path) as archive:
        names = set(archive.namelist())
        return tomllib.loads(archive.read("blender_manifest.toml").decode()), names


def test_built_zip_installs_enables_and_flies(tmp_path):
    out = tmp_path / "dist"
    assert build_extension.main(["--platforms", "linux-x64", "--out", str(out)]) == 0
    (zip_path,) = out.glob("qnav-*.zip")
    # One zip for Blender 4.2 to 5.x: scipy for both of Blender's Pythons, every wheel inside.
    manifest, names = built_manifest(zip_path)
    assert manifest["blender_version_min"] == "4.2.0" and manifest["platforms"] == ["linux-x64"]
    wheels = manifest["wheels"]
    assert {w for w in wheels if "/scipy-" in w and "-cp311-" in w}, wheels
    assert {w for w in wheels if "/scipy-" in w and "-cp313-" in w}, wheels
    for jit in ("numba", "llvmlite"):  # the compiled flight's compiler, for both Pythons too
        assert {w for w in wheels if f"/{jit}-" in w and "-cp311-" in w}, wheels
        assert {w for w in wheels if f"/{jit}-" in w and "-cp313-" in w}, wheels
    assert [w for w in wheels if "/qnav-" in w and w.endswith("-py3-none-any.whl")], wheels
    assert [w for w in wheels if "/threadpoolctl-" in w and w.endswith("-py3-none-any.whl")], wheels
    assert all(w.removeprefix("./") in names for w in wheels)
    home = tmp_path / "home"
    home.mkdir()
    env = subprocess_env(HOME=str(home))
    env.pop("PYTHONPATH", None)  # the core must come from the zip's wheel, not a checkout's path
    done = subprocess.run(
        [sys.executable, str(Path(__file__).with_name("install_extension.py")), str(zip_path),
         "window.txt"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
        env=env,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["enabled"], (result, done.stderr[-2000:])  # on this Blender's Python too
    assert result["module"] == "bl_ext.user_default.qnav"
    assert result["python"] == list(sys.version_info[:2])
    assert str(home) in result["qnav_core"]  # the core came from the extension's own wheel
    assert len(result["scipy"]) == 1 and str(home) in result["scipy"][0]  # this Python's wheel
    assert result["plan_fly"] == ["FINISHED"]  # the headless operator flew to the end
    assert result["blocks"] == 4 and result["tree_edges"] >= 10 and result["drone"]  # any load
    assert result["cleared"] == ["FINISHED"] and result["left"] == []
    assert str(home) in result["map"]  # the bundled maps travel with the extension
    # The bundled numba (not the test environment's) loads here and with it the kernel, no note.
    numba_file, kernel_file, note = result["numba"]
    assert str(home) in numba_file and str(home) in kernel_file and note is None, result["numba"]


def test_lean_zip_leaves_the_compiler_out(tmp_path):
    """``--no-numba``: scipy and the core only (the add-on flies the plain twin, with one note)."""
    assert build_extension.main(["--platforms", "linux-x64", "--out", str(tmp_path),
                                 "--no-numba"]) == 0
    (zip_path,) = tmp_path.glob("qnav-*.zip")
    manifest, _ = built_manifest(zip_path)
    assert not [w for w in manifest["wheels"] if "/numba-" in w or "/llvmlite-" in w]
    assert [w for w in manifest["wheels"] if "/scipy-" in w]
