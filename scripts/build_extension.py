"""Build the qnav Blender extension: one zip per platform, with the wheels it needs.

    python scripts/build_extension.py [--platforms linux-x64,windows-x64,macos-arm64,macos-x64]
                                      [--out dist] [--force]

Blender ships numpy but not scipy, so the extension bundles scipy (for each platform) and qnav's
own core (``qnav_core``, built here as a pure-Python wheel), so that the add-on imports
``qnav_core`` exactly as headless code does. The script stages the add-on's files in
``build/extension/`` with a copy of ``blender_manifest.toml`` whose ``wheels`` and ``platforms``
it fills in, then builds with Blender's own tool (``blender_ext.py build --split-platforms``,
from the bpy wheel). The repository's manifest stays the wheel-less template.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCIPY = "scipy==1.15.3"
"""Wheels for CPython 3.11 on every platform below, built against numpy 1.x like Blender's."""
PLATFORMS = {
    "linux-x64": ["manylinux_2_17_x86_64", "manylinux2014_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_12_0_arm64", "macosx_14_0_arm64"],
    "macos-x64": ["macosx_10_14_x86_64", "macosx_14_0_x86_64"],
}
ADDON_FILES = ("__init__.py", "blender_addon", "maps", "LICENSE")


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


def stage(platforms: list[str], staging: Path) -> list[str]:
    """Copy the add-on, fetch and build the wheels; returns the wheel paths for the manifest."""
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    for name in ADDON_FILES:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, staging / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(source, staging / name)
    wheels = staging / "wheels"
    wheels.mkdir()
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT))
    for platform in platforms:
        tags = [arg for tag in PLATFORMS[platform] for arg in ("--platform", tag)]
        run(sys.executable, "-m", "pip", "download", "-q", "--only-binary=:all:", "--no-deps",
            "--python-version", "3.11", *tags, SCIPY, "-d", str(wheels))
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
    staging = ROOT / "build" / "extension"
    wheels = stage(platforms, staging)
    write_manifest(staging, wheels, platforms)
    tool = str(blender_ext())
    run(sys.executable, tool, "validate", str(staging))
    split = ["--split-platforms"] if len(platforms) > 1 else []
    run(sys.executable, tool, "build", "--source-dir", str(staging), "--output-dir",
        str(args.out), *split)
    for zip_path in sorted(args.out.glob("qnav-*.zip")):
        print(f"wrote {zip_path} ({zip_path.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
