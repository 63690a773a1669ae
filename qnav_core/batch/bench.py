"""``qnav bench``: many missions through the executor seam, one CSV row each, nothing lost.

Each row is appended to the CSV (and flushed to the disk) as its mission ends, so a bench that is
interrupted (Ctrl-C, SIGTERM) or killed keeps every finished mission; ``resume=True`` then runs
only the missions the file does not have yet. The missions stream to warm worker processes
(``executor.ProcessExecutor``), each of which loads the compiled flight kernel once where numba's
cache holds it (``mission.kernels.preload_kernels``). A worker that dies makes its mission a ``crashed`` row
(rerun by the next resume), a fresh worker takes its place and the others go on. A row's
identity is its map (the path as given), its seed and ``options``, a key of every other setting
it was flown with (``options_key``).

What a row is (its columns, its identity, the worker's function) is a ``RowKind``: ``MISSIONS``
here, a team's rows in ``team_bench.py``; the streaming, resuming and crash handling are the same.

The command line (``qnav_core/cli/commands.py``) parses the arguments and prints; this module runs.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import signal
import statistics
from collections.abc import Callable, Mapping, Sequence
from contextlib import closing
from dataclasses import dataclass
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import Any, BinaryIO

from ..base.errors import OptionsError, QnavError
from ..base.interrupts import interrupting_signal, sigterm_interrupts
from ..base.outputs import check_output_file
from ..base.settings import parameters, replace_setting
from ..base.status import EXIT_FAILED, Status, signal_exit_code
from ..mission.kernels import preload_kernels
from ..mission.results import MissionReport
from ..mission.run import MissionOptions, run_mission
from ..world.maps import MapFile
from .executor import Crashed, held_signals, make_executor
from .limits import MAX_SEEDS

BENCH_FIELDS = tuple(f.name for f in dataclass_fields(MissionReport)
                     if f.name not in ("qnav_version", "parameters", "notes", "start", "goal")
                     ) + ("options",)
"""The CSV's columns: every scalar of the mission report, then ``options`` (``options_key``)."""

_NUMBERS = {f.name: int if str(f.type).startswith("int") else float
            for f in dataclass_fields(MissionReport) if str(f.type).split(" ")[0] in ("int", "float")}
"""The numeric columns, read back as numbers (an empty cell is None)."""

Job = tuple[str, MissionOptions]
"""One mission: the map as given and its options (seed included)."""


@dataclass(frozen=True)
class RowKind:
    """What one bench row is: its CSV columns, the columns that identify its job (a resumed
    bench skips a job whose identity has a row), what a worker runs on one task (a module-level
    function, so that it travels to a worker by name; it never raises), the tasks of the jobs
    (what a worker needs, read by the client) and a job's (or its task's) identity columns."""

    fields: tuple[str, ...]
    key: tuple[str, ...]
    numbers: Mapping[str, type]
    """The numeric columns, read back as numbers (an empty cell is None)."""
    run: Callable[[Any], dict]
    tasks: Callable[[Sequence[Any]], list[Any]]
    label: Callable[[Any], dict]

class BenchError(QnavError):
    """The CSV cannot be used (exists without resume or force, foreign columns, ...): a
    ``QnavError``, so that the command line prints it as one line like any other."""


@dataclass
class BenchOutcome:
    """What a bench did: the latest row of each of its missions, sorted by map then seed."""

    rows: list[dict]
    total: int
    """Missions in the bench."""
    skipped: int
    """Missions already done in the CSV (resume)."""
    ran: int
    """Rows written by this run."""
    interrupted_by: int | None = None
    """SIGINT or SIGTERM if the bench was interrupted."""
    retried: int = 0
    """Missions a cluster ran again because their worker was lost mid-task."""

    @property
    def finished(self) -> int:
        """Missions with a row: done before this run, or written by it."""
        return self.skipped + self.ran

    @property
    def exit_code(self) -> int:
        if self.interrupted_by is not None:
            return signal_exit_code(self.interrupted_by)
        return 0 if all(r.get("status") == Status.SUCCESS for r in self.rows) else EXIT_FAILED


def bench_jobs(maps: Sequence[str], seeds: int, options: MissionOptions) -> list[Job]:
    """Every map with seeds 0..seeds-1; OptionsError for more than ``MAX_SEEDS`` seeds."""
    if not 1 <= seeds <= MAX_SEEDS:
        raise OptionsError(f"{seeds:.6g} seeds is outside 1 <= seeds <= {MAX_SEEDS}")
    return [(str(m), replace_setting(options, seed=seed)) for m in maps for seed in range(seeds)]


def options_key(options: MissionOptions) -> str:
    """12 hex digits naming every setting but the seed: rows flown otherwise are other jobs."""
    values = {k: v for k, v in parameters(options).items() if k != "seed"}
    text = json.dumps(values, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _mission_label(job: Job | Task) -> dict:
    path, options = job[:2]
    return {"map": str(path), "seed": options.seed, "options": options_key(options)}


def job_identity(job: Any, kind: RowKind | None = None) -> tuple[str, ...]:
    kind = kind or MISSIONS
    label = kind.label(job)
    return tuple(str(label[name]) for name in kind.key)


def row_identity(row: dict, kind: RowKind | None = None) -> tuple[str, ...]:
    return tuple(str(row.get(name, "")) for name in (kind or MISSIONS).key)


Task = tuple[str, MissionOptions, "MapFile | None"]
"""What a worker gets for one job: the map as given, its options, and the map file's bytes
(read once by the client, so that a cluster's worker needs no access to the file; None when the
client could not read it, and then the mission reports why, as it would have there)."""


def _tasks(jobs: Sequence[Job]) -> list[Task]:
    files: dict[str, MapFile | None] = {}
    for path, _ in jobs:
        if path not in files:
            try:
                files[path] = MapFile.read(path)
            except QnavError:
                files[path] = None
    return [(path, options, files[path]) for path, options in jobs]


def _bench_one(task: Task) -> dict:
    """One mission of ``qnav bench``, in a worker: never raises (a crash becomes a row)."""
    path, options, map_file = task
    # Test hook (tests/core/test_bench.py): the mission of this seed kills its own worker.
    if os.environ.get("QNAV_BENCH_TEST_KILL_SEED") == str(options.seed):
        os.kill(os.getpid(), signal.SIGKILL)
    try:
        preload_kernels()  # once a process: a worker flies mission after mission on the compiled kernel
        return run_mission(map_file or path, options).report.to_dict()
    except Exception as err:  # noqa: BLE001 - one failing mission must not stop the others
        return {"map": str(path), "seed": options.seed, "status": Status.ERROR,
                "message": f"{type(err).__name__}: {err}"}


def bench_row(job: Any, result: dict | Crashed, kind: RowKind | None = None) -> dict:
    """The CSV row of a finished job: its report, or a ``crashed`` row naming how it died."""
    if isinstance(result, Crashed):
        result = {"status": Status.CRASHED, "message": result.describe()}
    return {**result, **(kind or MISSIONS).label(job)}


MISSIONS = RowKind(BENCH_FIELDS, ("map", "seed", "options"), _NUMBERS, _bench_one, _tasks,
                   _mission_label)
"""A mission's row: its report's scalars."""


def run_bench(jobs: Sequence[Any], out: Path, *, workers: int = 1, resume: bool = False,
              force: bool = False, progress: Callable[[float, str], None] | None = None,
              scheduler: str | None = None, kind: RowKind = MISSIONS) -> BenchOutcome:
    """Fly the jobs not yet in ``out`` (all of them unless ``resume``), appending a row as each
    ends: ``workers`` local processes, or the Dask cluster at ``scheduler``. Ctrl-C or SIGTERM
    stops the bench (the running missions are dropped, the finished ones kept): the outcome says
    so. Raises BenchError before anything runs if ``out`` cannot be used (and ClusterError if
    the cluster cannot be). ``kind``: what a row is (a mission's, or a team's)."""
    executor = make_executor(workers, scheduler)  # a cluster is reached (or not) before any work
    try:
        inputs = sorted({v for job in jobs for k, v in kind.label(job).items()
                         if k in ("map", "team")})
        earlier = open_bench_csv(out, resume=resume, force=force, inputs=inputs, kind=kind)
    except BenchError:
        executor.close()
        raise
    done = {row_identity(r, kind) for r in earlier if r.get("status") != Status.CRASHED}
    todo = [job for job in jobs if job_identity(job, kind) not in done]
    outcome = BenchOutcome(rows=[], total=len(jobs), skipped=len(jobs) - len(todo), ran=0)
    fresh: list[dict] = []
    progress = progress or (lambda fraction, text: None)
    with open(out, "ab", buffering=0) as handle, sigterm_interrupts():
        try:
            if handle.tell() == 0:
                with held_signals():
                    append_line(handle, kind.fields)
            progress(outcome.skipped / max(len(jobs), 1), f"{outcome.skipped} of {len(jobs)} missions")
            with closing(executor.submit_all(kind.run, kind.tasks(todo))) as results:
                for job, result in results:
                    row = bench_row(job, result, kind)
                    with held_signals():  # on disk and counted, or neither
                        append_line(handle, [row.get(name) for name in kind.fields])
                        fresh.append(row)
                        outcome.ran += 1
                    progress(outcome.finished / len(jobs), f"{outcome.finished} of {len(jobs)} missions")
        except KeyboardInterrupt as err:
            outcome.interrupted_by = interrupting_signal(err)
        outcome.retried = executor.retried if todo else 0
    latest = {row_identity(r, kind): r for r in [*earlier, *fresh]}
    mine = [latest[key] for key in (job_identity(job, kind) for job in jobs) if key in latest]
    outcome.rows = sorted(mine, key=lambda r: (str(r.get("map", "")), _seed(r)))
    return outcome


def append_line(handle: BinaryIO, cells: Sequence[Any]) -> None:
    """One CSV line appended to an unbuffered file and flushed to the disk, whole or not at all:
    a write cut short (a full disk) is cut off the file again before the BenchError. Line
    breaks inside a cell become spaces (so one line is one row)."""
    buffer = io.StringIO()
    csv.writer(buffer).writerow(
        [c.replace("\r", " ").replace("\n", " ") if isinstance(c, str) else c for c in cells])
    data = memoryview(buffer.getvalue().encode("utf-8"))
    fd = handle.fileno()
    start = os.lseek(fd, 0, os.SEEK_END)
    try:
        while data:
            data = data[os.write(fd, data):]
        os.fsync(fd)
    except OSError as err:
        try:
            os.ftruncate(fd, start)
        except OSError:
            pass  # the BenchError says the file is not usable; resume drops a cut-off line
        raise BenchError(f"{handle.name}: cannot write: {err.strerror or err}") from None


def open_bench_csv(out: Path, *, resume: bool, force: bool, inputs: Sequence[str] = (),
                   kind: RowKind | None = None) -> list[dict]:
    """Check that ``out`` can take the bench's rows (``outputs.check_output_file``: not a link,
    a folder or one of the ``inputs``) and return the rows already there (resume; a truncated
    last line is cut off the file). Without resume, an existing file is refused unless
    ``force``, which empties it."""
    if out.is_file() and not (resume or force):
        raise BenchError(f"{out} exists; pass --resume to finish its bench or --force to replace it")
    try:
        check_output_file(out, True, inputs)
    except QnavError as err:
        raise BenchError(str(err)) from None
    if not out.exists():
        return []
    if not resume:
        out.write_bytes(b"")
        return []
    return _read_rows(out, kind or MISSIONS)


def _read_rows(out: Path, kind: RowKind) -> list[dict]:
    data = out.read_bytes()
    whole = data[:data.rfind(b"\n") + 1]  # a last line without its end was cut short: drop it
    header = _header_line(kind.fields).encode()
    if not (whole.startswith(header) or (not whole and header.startswith(data))):
        raise BenchError(f"{out}: not a CSV of this qnav's bench (its columns differ); pass"
                         " --force to replace it or choose another --out")
    if len(whole) < len(data):
        os.truncate(out, len(whole))
    rows = []
    for cells in csv.reader(io.StringIO(whole[len(header):].decode("utf-8", errors="replace"))):
        if len(cells) == len(kind.fields):
            rows.append({name: _parse_cell(name, cell, kind.numbers)
                         for name, cell in zip(kind.fields, cells)})
    return rows


def _header_line(fields: Sequence[str]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer).writerow(fields)
    return buffer.getvalue()


def _parse_cell(name: str, cell: str, numbers: Mapping[str, type]) -> Any:
    if name not in numbers:
        return cell
    if cell == "":
        return None
    try:
        return numbers[name](cell)
    except ValueError:
        return cell


def _seed(row: dict) -> int:
    try:
        return int(row.get("seed", 0))
    except (TypeError, ValueError):
        return 0


def median(values) -> float:
    """The median of the numbers among ``values`` (a row's missing or NaN figures left out);
    NaN when there are none."""
    values = [v for v in values if isinstance(v, (int, float)) and v == v]
    return statistics.median(values) if values else float("nan")


def by_map(rows: list[dict]) -> list[tuple[str, list[dict], int]]:
    """The rows grouped by map, in the maps' order: (map, its rows, how many succeeded)."""
    groups = []
    for name in sorted({r.get("map", "") for r in rows}):
        group = [r for r in rows if r.get("map") == name]
        groups.append((name, group, sum(r.get("status") == Status.SUCCESS for r in group)))
    return groups


def bench_summary(rows: list[dict]) -> str:
    """Per map: success rate and medians of the main figures."""
    header = (f"{'map':<16} {'success':>8} {'plan s':>7} {'traj s':>7} {'sim s':>7} "
              f"{'flight s':>9} {'vs pm':>6} {'rms cm':>7} {'clear m':>8}")
    lines = [header, "-" * len(header)]
    for name, group, ok in by_map(rows):
        lines.append(
            f"{Path(name).stem:<16} {ok:>4}/{len(group):<3} "
            f"{median(r.get('planning_time_s') for r in group):>7.2f} "
            f"{median(r.get('trajectory_time_s') for r in group):>7.2f} "
            f"{median(r.get('simulation_wall_time_s') for r in group):>7.2f} "
            f"{median(r.get('flight_time_s') for r in group):>9.2f} "
            f"{median(r.get('flight_vs_point_mass') for r in group):>6.2f} "
            f"{median(r.get('tracking_rms_m') for r in group) * 100:>7.2f} "
            f"{median(r.get('min_clearance_m') for r in group):>8.3f}")
    return "\n".join(lines)
