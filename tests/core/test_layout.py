"""The core's promise: pure Python on numpy and scipy, never Blender; every public function typed
(the core's, the add-on's and the scripts')."""

from __future__ import annotations

import ast
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ALLOWED = {"numpy", "scipy", "qnav_core"}
OPTIONAL = {"plots.py": {"matplotlib", "mpl_toolkits"}, "cluster.py": {"distributed"},
            "video.py": {"imageio_ffmpeg"}, "kernel.py": {"numba"}, "jit.py": {"numba"},
            "viewer.py": {"plotly"}, "threads.py": {"threadpoolctl"}}
"""Optional dependencies, imported lazily by one module each: the plots' (the ``plot`` extra),
the browser page's (plotly: the ``view`` extra, and ``plot``),
threadpoolctl (a dependency, but a Blender extension may lack it),
the cluster's (the ``cluster`` extra: Dask, and ffmpeg from imageio-ffmpeg if not on the
PATH) and the compiled kernels' (the ``fast`` extra: numba, which ``base/jit.py`` asks
whether a kernel's cache is warm)."""


def core_modules():
    return sorted((ROOT / "qnav_core").rglob("*.py"))


def test_core_imports_only_numpy_scipy_and_stdlib():
    offenders = []
    for path in core_modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                allowed = ALLOWED | OPTIONAL.get(path.name, set())
                if top not in allowed and top not in sys.stdlib_module_names:
                    offenders.append(f"{path.relative_to(ROOT)}: {name}")
    assert offenders == []


def test_public_functions_have_return_annotations():
    missing = []
    typed = core_modules() + sorted((ROOT / "blender_addon").rglob("*.py")) + sorted(
        (ROOT / "scripts").glob("*.py"))
    for path in typed:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
                if node.returns is None:
                    missing.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert missing == []


def test_layout_and_manifest():
    for folder in ("qnav_core", "blender_addon", "scripts", "maps", "tests", "benchmarks"):
        assert (ROOT / folder).is_dir(), folder
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    for key in ("schema_version", "id", "version", "name", "tagline", "maintainer", "type",
                "blender_version_min", "license"):
        assert key in manifest, key
    assert manifest["blender_version_min"] == "4.2.0"
    assert "files" in manifest["permissions"]
