"""Render many missions: every MAP with seeds 0..N-1, one subfolder each, through qnav's executor
seam (worker processes today). A failing mission never stops the others; the summary at the end
says which failed, and the exit code is 1 if any did.

    python scripts/render_batch.py MAP... [--seeds N] [--jobs J] [--blender PATH] --out DIR
                                   [any option of render_mission.py, passed to every mission]

Each mission runs ``render_mission.py`` in its own process (the ``bpy`` module of this Python, or
a Blender binary with ``--blender``), its output kept in ``<subfolder>.log``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from qnav_core.arguments import make_parser
from qnav_core.executor import Crashed, make_executor

ROOT = Path(__file__).resolve().parent.parent
PROG = "render_batch.py"
RENDER_MISSION = ROOT / "scripts" / "render_mission.py"


def prepare_batch_folder(out: Path, force: bool) -> None:
    """The batch's folder: made if missing; an existing non-empty one only with ``force`` (each
    mission's subfolder is then checked by render_mission.py itself: it replaces only qnav's own
    files)."""
    if out.is_symlink():
        raise OSError(f"{out} is a symbolic link: refusing to write through it")
    if out.exists() and not out.is_dir():
        raise OSError(f"{out} exists and is not a directory")
    if out.exists() and any(out.iterdir()) and not force:
        raise OSError(f"{out} exists and is not empty; pass --force to write into it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OSError(f"{out}: cannot create ({err.strerror or err})") from None


def build_parser() -> argparse.ArgumentParser:
    parser = make_parser(
        prog=PROG, description="Render every MAP with several seeds, one subfolder each.",
        epilog="Any other option is passed to render_mission.py for every mission.")
    parser.add_argument("maps", nargs="+", metavar="MAP", help="map files")
    parser.add_argument("--seeds", type=int, default=1, metavar="N", help="seeds 0..N-1 (default 1)")
    parser.add_argument("--jobs", type=int, default=1, metavar="J",
                        help="missions at once (default 1: a render already uses every core)")
    parser.add_argument("--blender", metavar="PATH",
                        help="render with this Blender binary instead of the bpy module")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the subfolders")
    parser.add_argument("--force", action="store_true", help="write into a non-empty DIR")
    return parser


def command(job: dict) -> list[str]:
    """The command line that renders one mission."""
    args = [job["map"], "--seed", str(job["seed"]), "--out", job["out"], *job["extra"]]
    if job["blender"]:
        return [job["blender"], "-b", "--python-exit-code", "1", "--python", str(RENDER_MISSION),
                "--", *args]
    return [sys.executable, str(RENDER_MISSION), *args]


def log_file(job: dict) -> Path:
    """Beside the mission's subfolder: render_mission.py refuses a non-empty one."""
    return Path(job["out"] + ".log")


def render_one(job: dict) -> dict:
    """Run one mission's render; never raises (a failure is a result)."""
    t0 = time.perf_counter()
    log_path = log_file(job)
    try:
        with open(log_path, "w") as log:
            code = subprocess.run(command(job), stdout=log, stderr=subprocess.STDOUT).returncode
    except OSError as err:
        return {"code": 2, "seconds": time.perf_counter() - t0, "message": str(err)}
    lines = [line for line in log_path.read_text(errors="replace").splitlines()
             if line.startswith("render_mission.py:")]
    return {"code": code, "seconds": time.perf_counter() - t0,
            "message": lines[-1].removeprefix("render_mission.py: ") if lines else ""}


def main(argv: list[str] | None = None) -> int:
    args, extra = build_parser().parse_known_args(argv)
    if args.seeds < 1 or args.jobs < 1:
        print(f"{PROG}: error: --seeds and --jobs must be >= 1", file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        prepare_batch_folder(out, args.force)
    except OSError as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    jobs = [{"map": str(m), "seed": seed, "out": str(out / f"{Path(m).stem}_seed{seed}"),
             "blender": args.blender, "extra": extra}
            for m in args.maps for seed in range(args.seeds)]
    results = []
    for k, (job, result) in enumerate(make_executor(args.jobs).submit_all(render_one, jobs)):
        if isinstance(result, Crashed):  # the worker itself died (not the render it ran)
            result = {"code": 1, "seconds": 0.0, "message": result.describe()}
        state = "ok" if result["code"] == 0 else f"FAILED (exit {result['code']})"
        print(f"{PROG}: {k + 1} of {len(jobs)}: {job['out']}: {state} in {result['seconds']:.1f} s",
              file=sys.stderr, flush=True)
        results.append((job, result))
    failed = [(job, r) for job, r in results if r["code"] != 0]
    print(f"\n{'mission':<40} {'exit':>4} {'seconds':>8}  last line")
    for job, r in sorted(results, key=lambda jr: jr[0]["out"]):
        print(f"{Path(job['out']).name:<40} {r['code']:>4} {r['seconds']:>8.1f}  {r['message']}")
    print(f"\n{len(results) - len(failed)} of {len(results)} rendered, {len(failed)} failed"
          + (f" (logs: {', '.join(str(log_file(j)) for j, _ in failed)})"
             if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
