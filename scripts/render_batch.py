"""Render many missions: every MAP with seeds 0..N-1, one subfolder each, through qnav's executor
seam (worker processes today). A failing mission never stops the others; the summary at the end
says which failed, and the exit code is 1 if any did.

    python scripts/render_batch.py MAP... [--seeds N] [--jobs J] [--blender PATH] --out DIR
                                   [--scheduler tcp://HOST:8786 [--shared-out]]
                                   [any option of render_mission.py, passed to every mission]

Each mission runs ``render_mission.py`` in its own process (the ``bpy`` module of the worker's
Python, or a Blender binary with ``--blender``), its output kept in ``<subfolder>.log``. With
``--scheduler`` each mission is a task on that Dask cluster: the map travels as bytes and the
renders come back as bytes, which this process writes (the workers need qnav, from a checkout,
and bpy or Blender, not the client's files), unless ``--shared-out`` says that DIR is on a file
system every worker shares, and they write there themselves.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # the add-on's tasks: an install of qnav carries only the core
    sys.path.insert(0, str(ROOT))

from qnav_core.base.errors import QnavError  # noqa: E402
from qnav_core.base.outputs import OutputFolder, write_text_atomic  # noqa: E402
from qnav_core.batch.executor import Crashed, make_executor  # noqa: E402
from qnav_core.batch.limits import SCHEDULER_HELP  # noqa: E402
from qnav_core.cli.arguments import make_parser  # noqa: E402
from qnav_core.world.maps import MapFile  # noqa: E402

PROG = "render_batch.py"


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
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="render on this Dask cluster instead of locally: " + SCHEDULER_HELP)
    parser.add_argument("--shared-out", action="store_true",
                        help="with --scheduler: DIR is on a file system all workers share (they"
                             " write into it; otherwise their files come back to this process)")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the subfolders")
    parser.add_argument("--force", action="store_true", help="write into a non-empty DIR")
    return parser


def log_file(job: dict) -> Path:
    """Beside the mission's subfolder: render_mission.py refuses a non-empty one."""
    return Path(job["out"] + ".log")


def keep(job: dict, result: dict, force: bool) -> None:
    """Write what a cluster's worker sent back: the render's files into the mission's subfolder
    (an ``OutputFolder``: atomic, manifest, never through a link) and its log beside it."""
    folder = OutputFolder(job["out"], result["files"], force=force)
    folder.open()
    try:
        for name, data in result["files"].items():
            folder.write(name, lambda handle, data=data: handle.write(data))
        folder.finish()
    finally:
        folder.close()
    write_text_atomic(log_file(job), result["log"])


def _jobs(args: argparse.Namespace, extra: list[str], out: Path) -> list[dict]:
    shared = args.scheduler is None or args.shared_out
    data: dict[str, bytes | None] = {}
    for m in args.maps:
        try:
            data[m] = None if shared else MapFile.read(m).data
        except QnavError as err:
            raise OSError(str(err)) from None
    return [{"map": str(m), "map_data": data[m], "seed": seed, "extra": extra,
             "out": str(out / f"{Path(m).stem}_seed{seed}"), "blender": args.blender,
             "shared_out": shared}
            for m in args.maps for seed in range(args.seeds)]


def main(argv: list[str] | None = None) -> int:
    from blender_addon.render.tasks import render_mission_task, shipped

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
    try:
        jobs = _jobs(args, extra, out)
        executor = make_executor(args.jobs, args.scheduler)
    except (OSError, QnavError) as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    results = []
    for k, (job, result) in enumerate(executor.submit_all(shipped(render_mission_task), jobs)):
        if isinstance(result, Crashed):  # the worker itself died (not the render it ran)
            result = {"code": 1, "seconds": 0.0, "message": result.describe()}
        elif "files" in result:
            try:
                keep(job, result, args.force)
            except QnavError as err:
                result = {**result, "code": 2, "message": str(err)}
        state = "ok" if result["code"] == 0 else f"FAILED (exit {result['code']})"
        print(f"{PROG}: {k + 1} of {len(jobs)}: {job['out']}: {state} in {result['seconds']:.1f} s",
              file=sys.stderr, flush=True)
        results.append((job, result))
    failed = [(job, r) for job, r in results if r["code"] != 0]
    print(f"\n{'mission':<40} {'exit':>4} {'seconds':>8}  last line")
    for job, r in sorted(results, key=lambda jr: jr[0]["out"]):
        print(f"{Path(job['out']).name:<40} {r['code']:>4} {r['seconds']:>8.1f}  {r['message']}")
    if args.scheduler is not None:
        print(f"{executor.retried} of {len(results)} missions ran again on another"
              " Dask worker (theirs was lost mid-task)")
    print(f"\n{len(results) - len(failed)} of {len(results)} rendered, {len(failed)} failed"
          + (f" (logs: {', '.join(str(log_file(j)) for j, _ in failed)})"
             if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
