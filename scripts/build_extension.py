"""Build the qnav Blender extension: one zip per platform, with the wheels it needs.

    python scripts/build_extension.py [--platforms linux-x64,windows-x64,macos-arm64,macos-x64]
                                      [--out dist] [--force] [--no-numba]

Blender ships numpy but not scipy, so the extension bundles scipy (for each platform and each of
Blender's Pythons: 3.11 in Blender 4.2-5.0, 3.13 from 5.1 on) and qnav's own core (``qnav_core``,
built here as a pure-Python wheel from a clean copy of the sources), so that the add-on imports
``qnav_core`` exactly as headless code does, with threadpoolctl (pure Python). It bundles numba
and llvmlite too (the compiled flight loop, the ``fast`` extra), where PyPI has wheels of them:
linux-x64, windows-x64 and macos-arm64, not macos-x64 (numba 0.62.1 was the last with Intel Mac
wheels; Blender 4.5 LTS is the last Blender for Intel Macs), whose zip flies the plain twin, with
one note. ``--no-numba`` leaves them out everywhere (2.2-2.8x smaller zips:
``benchmarks/extension_size.py``). Blender derives the Pythons an extension supports from its
wheels' tags, so one zip per platform serves Blender 4.2 to 5.x. The script stages the add-on's
files in a temporary folder with a copy of ``blender_manifest.toml`` whose ``wheels`` and
``platforms`` it fills in, then builds with Blender's own tool (``blender_ext.py build
--split-platforms``, from the bpy wheel). The repository's manifest stays the wheel-less template.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCIPY = "scipy==1.16.3"
"""One release with CPython 3.11 and 3.13 wheels on every platform below, accepting numpy 1.25.2
to 2.5 (Blender 4.x ships numpy 1.26, bpy 5.3 pulls 2.5); 1.15.3 caps numpy below 2.5, and 1.17+
ships only manylinux_2_27/2_28 Linux wheels."""
THREADPOOLCTL = "threadpoolctl==3.8.0"
"""Pure Python, one wheel for every platform: scipy's BLAS held to one thread in the time
allocation (``qnav_core/base/threads.py``; without it the add-on runs, unlimited)."""
PYTHONS = ("3.11", "3.13")
"""Blender's Pythons: 3.11 in Blender 4.2 LTS to 5.0, 3.13 from Blender 5.1 on."""
PLATFORMS = {
    "linux-x64": ["manylinux_2_17_x86_64", "manylinux2014_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_12_0_arm64", "macosx_14_0_arm64"],
    "macos-x64": ["macosx_10_14_x86_64", "macosx_14_0_x86_64"],
}
NUMBA = ("numba==0.68.1", "llvmlite==0.50.0")
"""The compiled flight's compiler (the ``fast`` extra), one release for both of Blender's Pythons:
numba 0.68.1 accepts numpy 1.22 to 2.5 (Blender 4.2-5.0 ship 1.26, bpy 5.3 pulls 2.5)."""
NUMBA_PLATFORMS = {
    "linux-x64": ["manylinux_2_28_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_12_0_arm64", "macosx_14_0_arm64"],
}
"""Where numba and llvmlite have wheels, and their tags: on Linux only manylinux_2_27/2_28 (glibc
2.28, as Blender's own Linux builds since 4.2); none for macOS x86_64."""
ADDON_FILES = ("__init__.py", "blender_addon", "maps", "LICENSE")
CORE_FILES = ("pyproject.toml", "setup.py", "README.md", "LICENSE", "qnav_core", "maps")
"""What building the qnav_core wheel reads (copied, so that no stale build/ folder leaks in)."""


def blender_ext() -> Path:
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("error: the bpy module is needed for Blender's extension tool"
                         " (pip install -e '.[blender]')")
    tools = sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not tools:
        raise SystemExit("error: blender_ext.py not found inside the bpy wheel")
    return tools[-1]


def run(*cmd: str) -> None:
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"error: {' '.join(cmd[:4])} ... failed: "
                         f"{(done.stderr or done.stdout).strip().splitlines()[-1:]}")


def copy(names: tuple[str, ...], target: Path) -> None:
    """Copy these files and folders of the repository into ``target``."""
    target.mkdir(parents=True)
    for name in names:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, target / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(source, target / name)


def stage(platforms: list[str], staging: Path, numba: bool = True) -> list[str]:
    """Copy the add-on, fetch and build the wheels (numba's too, with ``numba``, where it has
    them); returns the wheel paths for the manifest."""
    addon = staging / "extension"
    copy(ADDON_FILES, addon)
    copy(CORE_FILES, staging / "core")
    wheels = addon / "wheels"
    wheels.mkdir()
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels),
        str(staging / "core"))
    run(sys.executable, "-m", "pip", "download", "-q", "--only-binary=:all:", "--no-deps",
        THREADPOOLCTL, "-d", str(wheels))
    for platform in platforms:
        tags = [arg for tag in PLATFORMS[platform] for arg in ("--platform", tag)]
        for python in PYTHONS:
            run(sys.executable, "-m", "pip", "download", "-q", "--only-binary=:all:", "--no-deps",
                "--python-version", python, *tags, SCIPY, "-d", str(wheels))
            if numba and platform in NUMBA_PLATFORMS:
                jit_tags = [arg for tag in NUMBA_PLATFORMS[platform] for arg in ("--platform", tag)]
                run(sys.executable, "-m", "pip", "download", "-q", "--only-binary=:all:",
                    "--no-deps", "--python-version", python, *jit_tags, *NUMBA, "-d", str(wheels))
    return sorted(f"./wheels/{w.name}" for w in wheels.glob("*.whl"))


def write_manifest(staging: Path, wheels: list[str], platforms: list[str]) -> None:
    text = (ROOT / "blender_manifest.toml").read_text()
    text = re.sub(r"(?m)^(platforms|wheels) = \[.*?\]\n", "", text, flags=re.S)
    block = ("platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n"
             + "wheels = [\n" + "".join(f'  "{w}",\n' for w in wheels) + "]\n")
    text = text.replace("[permissions]", block + "\n[permissions]", 1)
    (staging / "blender_manifest.toml").write_text(text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--platforms", default=",".join(PLATFORMS),
                        help=f"comma-separated, of {', '.join(PLATFORMS)} (default: all)")
    parser.add_argument("--out", type=Path, default=ROOT / "dist", help="where the zips go")
    parser.add_argument("--force", action="store_true", help="replace existing zips in --out")
    parser.add_argument("--no-numba", dest="numba", action="store_false",
                        help="leave numba and llvmlite out (the add-on then flies the plain twin;"
                             " 85-130 MB less a zip)")
    args = parser.parse_args(argv)
    platforms = [p for p in args.platforms.split(",") if p]
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown:
        parser.error(f"unknown platform {unknown[0]!r} (known: {', '.join(PLATFORMS)})")
    args.out.mkdir(parents=True, exist_ok=True)
    if any(args.out.glob("qnav-*.zip")) and not args.force:
        print(f"error: {args.out} already holds qnav zips; pass --force to replace them",
              file=sys.stderr)
        return 2
    tool = str(blender_ext())
    with tempfile.TemporaryDirectory(prefix="qnav-extension-") as temp:
        wheels = stage(platforms, Path(temp), numba=args.numba)
        staging = Path(temp) / "extension"
        write_manifest(staging, wheels, platforms)
        run(sys.executable, tool, "validate", str(staging))
        split = ["--split-platforms"] if len(platforms) > 1 else []
        run(sys.executable, tool, "build", "--source-dir", str(staging), "--output-dir",
            str(args.out), *split)
    for zip_path in sorted(args.out.glob("qnav-*.zip")):
        print(f"wrote {zip_path} ({zip_path.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
