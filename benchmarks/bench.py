"""``qnav bench``'s missions per minute: this checkout against an earlier one, side by side in one run.

    python benchmarks/bench.py [--before PATH] [--commit 1242278] [--repeats 3] [--seeds 6]
                               [--budget 0.5] [--jobs 2] [--maps window,forest] [--no-plain]
                               [--base PATH]

Each run is one ``qnav bench maps/window.txt maps/forest.txt --seeds 6 --time-budget 0.5 --jobs 2
--out bench.csv --force`` in a fresh process (the same command for every checkout, on copies of
this checkout's maps in a scratch folder), the checkouts taking turns, so that all see the same
machine; one warm-up run of each comes first and is not counted. The earlier checkout is a git
worktree (``--before``; made from ``--commit`` with ``git worktree add`` when the folder does not
exist yet) put first on ``PYTHONPATH``, with the editable install's finder taken off the path (it
would lend the earlier checkout modules it does not have). ``--base PATH`` measures one more
checkout between them (say, this branch's parent: ``git archive COMMIT | tar -x -C PATH``).
"after, QNAV_JIT=0" is this checkout with the flights on the plain simulator: what the warm
workers give without the compiled kernel (``--no-plain`` leaves it out). This checkout's kernel
is put into numba's cache first, as any long flight after install does. The table gives the
median wall time (the whole process: interpreter, imports, every mission, the summary) over the
repeats, the median CPU time of the bench and its workers (less sensitive to other work on the
machine), missions per minute at the median wall time, and the speed-up over the earlier checkout.
"""

from __future__ import annotations

import argparse
import csv
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from installed import child_env

ROOT = Path(__file__).resolve().parents[1]

DRIVER = r'''
import runpy, sys
# Only the checkout on PYTHONPATH: an editable install's finder would lend it missing modules.
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in (
    f.__module__ if isinstance(f, type) else type(f).__module__).lower()]
import qnav_core
print("QNAV_CORE " + qnav_core.__file__, file=sys.stderr, flush=True)
sys.argv = ["qnav", *sys.argv[1:]]
runpy.run_module("qnav_core.cli", run_name="__main__", alter_sys=True)
'''


def before_checkout(path: Path, commit: str) -> Path:
    if not path.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit],
                       check=True, capture_output=True)
    return path


def warm_kernel(checkout: Path) -> None:
    """The checkout's compiled flight kernel into numba's cache (loaded from there if it is in)."""
    code = "from qnav_core.flight.compiled import compile_kernel; compile_kernel()"
    subprocess.run([sys.executable, "-c", code], env=child_env(PYTHONPATH=str(checkout)),
                   check=True, cwd=checkout)


def run_once(checkout: Path, env: dict[str, str], argv: list[str], scratch: Path) -> dict:
    """One ``qnav bench`` in a fresh process with ``checkout`` first on the path: its wall time,
    the CPU time of it and its workers, and the rows it wrote."""
    out = scratch / "bench.csv"
    env = child_env(**env, PYTHONPATH=str(checkout))
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", DRIVER, *argv, "--out", out.name, "--force"],
                          capture_output=True, text=True, env=env, cwd=scratch)
    wall = time.perf_counter() - start
    now = resource.getrusage(resource.RUSAGE_CHILDREN)  # the bench and its workers, all waited for
    cpu = now.ru_utime + now.ru_stime - used.ru_utime - used.ru_stime
    loaded = next((line.split(" ", 1)[1] for line in done.stderr.splitlines()
                   if line.startswith("QNAV_CORE ")), "")
    if done.returncode not in (0, 1) or not loaded.startswith(str(checkout)):
        raise SystemExit(f"bench: {checkout} (qnav_core from {loaded or '?'}): exit code"
                         f" {done.returncode}: {done.stderr.strip()[-500:]}")
    with open(out, newline="") as handle:
        rows = list(csv.DictReader(handle))
    return {"wall": wall, "cpu": cpu, "missions": len(rows),
            "success": sum(row["status"] == "success" for row in rows)}


def table(results: dict[str, list[dict]]) -> str:
    head = (f"{'checkout':<28} {'missions':>8} {'success':>8} {'wall s':>8} {'cpu s':>7}"
            f" {'missions/min':>13} {'speed-up':>9}")
    lines = [head, "-" * len(head)]
    base = None
    for name, runs in results.items():
        missions = statistics.median(run["missions"] for run in runs)
        success = statistics.median(run["success"] for run in runs)
        wall = statistics.median(run["wall"] for run in runs)
        cpu = statistics.median(run["cpu"] for run in runs)
        rate = missions / wall * 60
        base = base or rate
        lines.append(f"{name:<28} {missions:>8g} {success:>8g} {wall:>8.2f} {cpu:>7.1f} {rate:>13.1f}"
                     f" {rate / base:>8.2f}x")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--before", type=Path, default=Path(tempfile.gettempdir()) / "qnav-before")
    parser.add_argument("--commit", default="1242278")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--budget", type=float, default=0.5)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--maps", default="window,forest")
    parser.add_argument("--no-plain", action="store_true",
                        help="leave out this checkout with the plain simulator (QNAV_JIT=0)")
    parser.add_argument("--base", type=Path, help="one more checkout to measure, e.g. the parent")
    args = parser.parse_args()
    before = before_checkout(args.before, args.commit)
    runs = {f"before ({args.commit})": (before, {})}
    if args.base is not None:
        runs[f"base ({args.base.name})"] = (args.base.resolve(), {})
    runs["after (this checkout)"] = (ROOT, {})
    if not args.no_plain:
        runs["after, QNAV_JIT=0"] = (ROOT, {"QNAV_JIT": "0"})
    names = [f"maps/{name}.txt" for name in args.maps.split(",")]
    argv = ["bench", *names, "--seeds", str(args.seeds), "--time-budget", str(args.budget),
            "--jobs", str(args.jobs)]
    warm_kernel(ROOT)
    results: dict[str, list[dict]] = {name: [] for name in runs}
    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder)
        (scratch / "maps").mkdir()
        for name in names:
            shutil.copy(ROOT / name, scratch / name)
        for checkout, env in runs.values():  # warm-up: caches, the page cache
            run_once(checkout, env, argv, scratch)
        for repeat in range(args.repeats):
            for name, (checkout, env) in runs.items():
                run = run_once(checkout, env, argv, scratch)
                results[name].append(run)
                print(f"{name} {repeat}: {run['wall']:.2f} s ({run['cpu']:.1f} s CPU),"
                      f" {run['missions']} missions",
                      file=sys.stderr)
    print(f"qnav {' '.join(argv)}: median of {args.repeats} runs each, taking turns")
    print(table(results))


if __name__ == "__main__":
    main()
