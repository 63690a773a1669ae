"""A qnav wheel, installed outside the checkout, carries the bundled maps and flies the default
map; the package metadata admits the Pythons and numpys of Blender 4.2 LTS to 5.x."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from packaging.markers import Marker
from packaging.specifiers import SpecifierSet
from tools import subprocess_env

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import build_extension  # noqa: E402 - the extension's build copies the core the same way


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a clean copy of the sources (no build/ folder of the checkout's)."""
    base = tmp_path_factory.mktemp("wheel")
    source = base / "src"
    build_extension.copy(build_extension.CORE_FILES, source)
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                           str(base / "dist"), str(source)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    (path,) = (base / "dist").glob("qnav-*.whl")
    return path


def test_the_wheel_carries_every_bundled_map(wheel):
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
    expected = {f"qnav_core/base/bundled_maps/{p.name}" for p in (ROOT / "maps").glob("*.txt")}
    assert len(expected) >= 7 and expected <= names
    assert {"qnav_core/vehicles/vehicles.toml", "qnav_core/flight/control/gains.toml"} <= names


def test_qnav_flies_from_a_wheel_installed_outside_the_checkout(wheel, tmp_path):
    site = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                           str(site), str(wheel)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    work = tmp_path / "elsewhere"
    work.mkdir()
    # The installed copy comes first on the path (the checkout's editable finder comes last).
    env = subprocess_env(PYTHONPATH=str(site))
    where = subprocess.run(
        [sys.executable, "-c", "import json, qnav_core, qnav_core.base.resources as r;"
         " print(json.dumps([qnav_core.__file__, str(r.default_map_path())]))"],
        capture_output=True, text=True, cwd=work, env=env, timeout=60)
    assert where.returncode == 0, where.stderr
    package, default_map = json.loads(where.stdout)
    assert package.startswith(str(site)) and default_map.startswith(str(site))
    assert not default_map.startswith(str(ROOT))
    flown = subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly", "--out", "out",
                            "--no-plots", "--iterations", "300"],
                           capture_output=True, text=True, cwd=work, env=env, timeout=300)
    assert flown.returncode == 0, flown.stderr[-2000:]
    report = json.loads((work / "out" / "report.json").read_text())
    assert report["status"] == "success" and report["map"].startswith(str(site))


def project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


@pytest.mark.parametrize(("python", "allowed"), [
    ("3.10", False), ("3.11", True), ("3.12", True), ("3.13", True), ("3.14", False)])
def test_pythons_of_blender_4_2_to_5_x_are_admitted(python, allowed):
    assert (python in SpecifierSet(project()["requires-python"])) is allowed


@pytest.mark.parametrize(("python", "bpy"), [("3.11", "4.5"), ("3.12", None), ("3.13", "5.3")])
def test_the_blender_extra_picks_the_bpy_of_the_interpreter(python, bpy):
    """Evaluated against each interpreter's environment, as pip would."""
    env = {**dict(os.environ), "python_version": python, "python_full_version": f"{python}.0"}
    env = {k: v for k, v in env.items() if k in ("python_version", "python_full_version")}
    picked = []
    for requirement in project()["optional-dependencies"]["blender"]:
        spec, _, marker = requirement.partition(";")
        if not marker or Marker(marker).evaluate(env):
            picked.append(spec.strip())
    assert picked == ([] if bpy is None else [f"bpy=={bpy}.*"])


@pytest.mark.parametrize("numpy", ["1.26.4", "2.0.0", "2.5.5"])
def test_numpy_1_and_2_are_admitted(numpy):
    (requirement,) = [d for d in project()["dependencies"] if d.startswith("numpy")]
    assert numpy in SpecifierSet(requirement.removeprefix("numpy"))
