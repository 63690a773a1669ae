"""Nothing a user made is lost, nothing is half-written: atomic files, a manifest of qnav's own
files, a lock per folder, links and inputs refused, signals that clean up after themselves."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from tools import as_from_a_terminal, fill_disk

from qnav_core.base.outputs import LOCK, MANIFEST, OutputError, OutputFolder, check_output_file
from qnav_core.base.resources import maps_dir

WINDOW = str(maps_dir() / "window.txt")
SEALED = "boundary 0 0 0 10 10 3\nblock 5 0 0 5.5 10 3\nstart 1 1 1\ngoal 9 9 1\n"


def qnav(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qnav_core.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def one_error_line(done: subprocess.CompletedProcess, needle: str) -> None:
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and needle in errors[0], done.stderr


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.is_symlink()}


def test_a_link_with_one_of_qnavs_names_is_never_written_through(tmp_path):
    users = tmp_path / "thesis.tex"
    users.write_text("my thesis\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.json").symlink_to(users)
    one_error_line(qnav("fly", WINDOW, "--iterations", "200", "--out", str(out), "--force"),
                   "report.json")
    assert users.read_text() == "my thesis\n" and (out / "report.json").is_symlink()
    plan_link = tmp_path / "plan.json"
    plan_link.symlink_to(users)
    one_error_line(qnav("plan", WINDOW, "--out", str(plan_link), "--force"), "symbolic link")
    assert users.read_text() == "my thesis\n"


def test_force_replaces_only_qnavs_own_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.json").write_text("the user's own report\n")
    (out / "notes.txt").write_text("keep me\n")
    one_error_line(qnav("fly", WINDOW, "--iterations", "200", "--out", str(out), "--force"),
                   "was not written by qnav")
    assert (out / "report.json").read_text() == "the user's own report\n"
    (out / "report.json").unlink()
    done = qnav("fly", WINDOW, "--iterations", "300", "--out", str(out), "--force", "--no-plots")
    assert done.returncode == 0, done.stderr
    assert (out / "notes.txt").read_text() == "keep me\n"  # not qnav's: untouched
    manifest = json.loads((out / MANIFEST).read_text())["files"]
    assert set(manifest) == {"report.json", "mission.npz"}
    # A file qnav wrote but the user then edited is no longer qnav's to replace.
    with open(out / "mission.npz", "ab") as handle:
        handle.write(b"edited")
    one_error_line(qnav("fly", WINDOW, "--iterations", "200", "--out", str(out), "--force"),
                   "mission.npz was not written by qnav (or was changed since)")


def test_the_input_map_is_never_an_output(tmp_path):
    own = tmp_path / "map.txt"
    shutil.copy(WINDOW, own)
    before = own.read_bytes()
    one_error_line(qnav("plan", str(own), "--out", str(own), "--force"), "this run's input")
    (tmp_path / "report.json").write_text((maps_dir() / "window.txt").read_text())
    one_error_line(qnav("fly", str(tmp_path / "report.json"), "--out", str(tmp_path), "--force"),
                   "this run's input")
    assert own.read_bytes() == before


def test_a_failed_rerun_leaves_no_stale_files(tmp_path):
    out = tmp_path / "out"
    assert qnav("fly", WINDOW, "--iterations", "300", "--out", str(out)).returncode == 0
    assert (out / "position.png").exists()
    sealed = tmp_path / "sealed.txt"
    sealed.write_text(SEALED)
    done = qnav("fly", str(sealed), "--iterations", "200", "--out", str(out), "--force")
    assert done.returncode == 3, done.stderr
    assert json.loads((out / "report.json").read_text())["status"] == "no_path"
    assert not list(out.glob("*.png"))  # the old flight's plots are gone with it
    with np.load(out / "mission.npz") as npz:
        assert "pos" not in npz.files  # the new (failed) mission's arrays, not the old flight


def test_interrupted_writes_leave_the_old_state_or_none(tmp_path, monkeypatch):
    out = tmp_path / "run"

    def interrupted(handle, **arrays):
        handle.write(b"PK\x03\x04 half an npz")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", interrupted)
    with pytest.raises(KeyboardInterrupt), OutputFolder(out, {"report.json", "mission.npz"}) as f:
        f.write_text("report.json", "{}")
        f.write("mission.npz", lambda handle: np.savez_compressed(handle, a=np.zeros(3)))
    assert not out.exists()  # this run made the folder and did not finish: nothing left


def test_a_second_run_into_the_same_folder_is_refused_and_signals_clean_up(tmp_path):
    out = tmp_path / "busy"
    first = subprocess.Popen([sys.executable, "-m", "qnav_core.cli", "fly", WINDOW,
                              "--time-budget", "60", "--out", str(out)],
                             stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 30
    while not (out / LOCK).exists() and time.time() < deadline:
        time.sleep(0.05)
    assert (out / LOCK).exists()
    one_error_line(qnav("fly", WINDOW, "--iterations", "100", "--out", str(out)),
                   f"in use by another qnav run (pid {first.pid}")
    first.send_signal(signal.SIGTERM)
    _, err = first.communicate(timeout=30)
    assert first.returncode == 143 and "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("qnav fly: terminated (SIGTERM)")
    assert not out.exists()  # it made the folder and finished nothing: no empty folder left
    second = subprocess.Popen([sys.executable, "-m", "qnav_core.cli", "fly", WINDOW,
                               "--time-budget", "60", "--out", str(out)],
                              stderr=subprocess.PIPE, text=True, preexec_fn=as_from_a_terminal)
    while not (out / LOCK).exists() and time.time() < deadline + 30:
        time.sleep(0.05)
    second.send_signal(signal.SIGINT)
    _, err = second.communicate(timeout=30)
    assert second.returncode == 130 and "Traceback" not in err and not out.exists()


@pytest.mark.parametrize(("make", "args", "needle"), [
    (lambda d: (d / "x").mkdir(), ["plan", WINDOW, "--out", "{d}/x"], "is a directory"),
    (lambda d: (d / "f").write_text("f"), ["plan", WINDOW, "--out", "{d}/f/plan.json"],
     "is not a directory"),
    (lambda d: (d / "f").write_text("f"), ["fly", WINDOW, "--out", "{d}/f"],
     "exists and is not a directory"),
    (lambda d: (d / "f").write_text("f"), ["fly", WINDOW, "--out", "{d}/f/sub"], "cannot create"),
])
def test_outputs_that_cannot_be_are_one_line(tmp_path, make, args, needle):
    make(tmp_path)
    one_error_line(qnav(*[a.format(d=tmp_path) for a in args]), needle)


def unprivileged() -> list[str]:
    """A command prefix that runs without root's power over file permissions (root writes
    anywhere): the same user with every capability dropped, so that a folder's mode bits hold
    for it as for any user (running as ``nobody`` instead would need the interpreter, under
    /root, to be readable by everyone)."""
    if os.geteuid() != 0:
        return []
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("setpriv is not installed")
    return [setpriv, "--bounding-set=-all", "--inh-caps=-all"]


def test_unwritable_outputs_are_refused_before_any_work():
    base = Path(tempfile.mkdtemp(prefix="qnav-perm-"))
    try:
        base.chmod(0o755)
        locked = base / "locked"
        locked.mkdir(mode=0o555)
        env = {**os.environ, "HOME": str(base), "PYTHONDONTWRITEBYTECODE": "1"}
        for args, needle in ((["fly", WINDOW, "--out", str(locked / "out")], "cannot create"),
                             (["fly", WINDOW, "--out", str(locked)], "not writable"),
                             (["plan", WINDOW, "--out", str(locked / "p.json")], "not writable")):
            done = subprocess.run([*unprivileged(), sys.executable, "-m", "qnav_core.cli", *args],
                                  capture_output=True, text=True, timeout=60, env=env)
            one_error_line(done, needle)  # the check's words: refused before any work
        assert sorted(p.name for p in locked.iterdir()) == []
    finally:
        shutil.rmtree(base, ignore_errors=True)


def test_check_output_file_in_process(tmp_path):
    with pytest.raises(OutputError, match="exists; pass --force"):
        (tmp_path / "a").write_text("a")
        check_output_file(tmp_path / "a", force=False)
    assert check_output_file(tmp_path / "a", force=True) == tmp_path / "a"
    snapshot_before = snapshot(tmp_path)
    with pytest.raises(OutputError, match="input"):
        check_output_file(tmp_path / "a", force=True, inputs=[tmp_path / "a"])
    assert snapshot(tmp_path) == snapshot_before


# ------------------------------------------------------------------ issue 24, "Nothing lost, round two"

import hashlib  # noqa: E402
import resource  # noqa: E402
import stat  # noqa: E402
import textwrap  # noqa: E402

from hypothesis import given  # noqa: E402
from hypothesis import settings as hypothesis_settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

MEMORY_CAP = 2 << 30
"""Address space for a qnav that a regression could make read or build without end."""


def limited() -> None:
    """In the child: a bounded address space, so that a regression fails instead of eating the
    machine."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def qnav_bounded(*args: str, timeout: float = 90, cwd=None) -> subprocess.CompletedProcess:
    """``qnav`` with bounded memory and time (a hang or an endless read is a failure, not a
    stuck test)."""
    try:
        return subprocess.run([sys.executable, "-m", "qnav_core.cli", *args], capture_output=True,
                              text=True, timeout=timeout, preexec_fn=limited, cwd=cwd)
    except subprocess.TimeoutExpired:
        pytest.fail(f"qnav {' '.join(args)} hung for {timeout} s")


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_force_never_removes_what_a_manifest_names_but_this_run_does_not_own(tmp_path):
    shared = tmp_path / "shared"
    shared.mkdir()
    (shared / "thesis.txt").write_text("my thesis\n")
    shutil.copy(WINDOW, shared / "map.txt")
    files = {"thesis.txt": None, "map.txt": sha(shared / "map.txt"), "../outside.txt": None}
    (tmp_path / "outside.txt").write_text("outside\n")
    (shared / MANIFEST).write_text(json.dumps({"files": files}))
    done = qnav("fly", str(shared / "map.txt"), "--iterations", "300", "--out", str(shared),
                "--force", "--no-plots")
    assert done.returncode == 0, done.stderr
    assert (shared / "thesis.txt").read_text() == "my thesis\n"
    assert (shared / "map.txt").read_bytes() == Path(WINDOW).read_bytes()
    assert (tmp_path / "outside.txt").read_text() == "outside\n"
    assert set(json.loads((shared / MANIFEST).read_text())["files"]) == {"report.json",
                                                                           "mission.npz"}


NAMES = ["report.json", "mission.npz", "thesis.txt", "map.txt", ".draft.tmp", "../up.txt"]


@hypothesis_settings(max_examples=60, deadline=None)
@given(entries=st.dictionaries(st.sampled_from(NAMES), st.sampled_from(
    ["right", "wrong", None, 5, [], "x" * 64])),
    present=st.sets(st.sampled_from(NAMES[:5])))
def test_force_removes_only_own_names_whose_bytes_match(entries, present):
    with tempfile.TemporaryDirectory() as base:
        folder = Path(base) / "out"
        folder.mkdir()
        for name in present:
            (folder / name).write_text(f"bytes of {name}\n")
        (Path(base) / "up.txt").write_text("up\n")
        files = {}
        for name, digest in entries.items():
            target = folder / name
            files[name] = (sha(target) if digest == "right" and target.is_file() else
                           "0" * 64 if digest == "right" or digest == "wrong" else digest)
        (folder / MANIFEST).write_text(json.dumps({"files": files}))
        before = snapshot(Path(base))
        run = OutputFolder(folder, {"report.json", "mission.npz"}, force=True,
                           inputs=[folder / "map.txt"])
        try:
            run.open()
        except OutputError:
            pass
        finally:
            run.close()
        after = snapshot(Path(base))
        for name, data in before.items():
            own = Path(name).parent == Path("out") and Path(name).name in run.names
            matched = own and entries.get(Path(name).name) == "right"
            assert name in after or matched or name == f"out/{MANIFEST}", name
            if name in after:
                assert after[name] == data


def make_fifo(path: Path) -> None:
    os.mkfifo(path)


def make_device(path: Path, minor: int = 3) -> None:
    """A character device node (1, minor): /dev/null's numbers by default, /dev/zero's with 5."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
    except (PermissionError, OSError) as err:
        pytest.skip(f"cannot make a device node here: {err}")


@pytest.mark.parametrize("make", [
    lambda p: p.mkdir(),
    make_fifo,
    lambda p: p.symlink_to("/dev/zero"),
    lambda p: p.write_text("[" * 100_000 + "]" * 100_000),
    lambda p: p.write_text(json.dumps({"files": {}, "pad": "x" * (2 << 20)})),
], ids=["directory", "fifo", "link-to-dev-zero", "nested-100000", "three-mib"])
def test_a_manifest_that_is_not_a_small_regular_json_file_is_one_line(tmp_path, make):
    out = tmp_path / "out"
    out.mkdir()
    make(out / MANIFEST)
    one_error_line(qnav_bounded("fly", WINDOW, "--iterations", "100", "--out", str(out),
                                "--force"), MANIFEST)


def test_an_interrupted_run_removes_only_its_own_temporaries(tmp_path, monkeypatch):
    out = tmp_path / "run"
    out.mkdir()
    users = [".draft.tmp", ".report.json.abc.tmp", ".mission.npz.x.tmp"]
    for name in users:
        (out / name).write_text("the user's\n")

    def interrupted(handle, **arrays):
        handle.write(b"PK\x03\x04 half an npz")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", interrupted)
    with pytest.raises(KeyboardInterrupt), \
            OutputFolder(out, {"report.json", "mission.npz"}, force=True) as f:
        f.write_text("report.json", "{}")
        f.write("mission.npz", lambda handle: np.savez_compressed(handle, a=np.zeros(3)))
    assert sorted(p.name for p in out.iterdir()) == sorted(users)
    assert all((out / name).read_text() == "the user's\n" for name in users)


RACER = textwrap.dedent("""
    import os, sys
    from qnav_core.base.outputs import OutputError, OutputFolder
    folder = sys.argv[1]
    for line in sys.stdin:
        if line.strip() != "go":
            break
        run = OutputFolder(folder, {"report.json", "mission.npz"}, force=True)
        try:
            run.open()
        except OutputError as err:
            print("lost", err, flush=True)
            continue
        print("won", flush=True)
        run.write_text("mission.npz", f"mission of {os.getpid()}\\n")
        run.write_text("report.json", f"report of {os.getpid()}\\n")
        run.finish()
        sys.stdin.readline()  # "release": held until the other has tried and said so
        run.close()
        print("done", flush=True)
""")


def test_exactly_one_of_two_simultaneous_runs_holds_the_lock(tmp_path):
    tries = 200
    folder = tmp_path / "shared"
    racers = [subprocess.Popen([sys.executable, "-c", RACER, str(folder)], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True, bufsize=1) for _ in range(2)]
    try:
        for attempt in range(tries):
            for racer in racers:
                racer.stdin.write("go\n")
            for racer in racers:
                racer.stdin.flush()
            said = [racer.stdout.readline().strip() for racer in racers]
            winners = [r for r, s in zip(racers, said) if s == "won"]
            assert len(winners) == 1, (attempt, said)
            assert any(s.startswith("lost") and "in use by another qnav run (pid "
                       f"{winners[0].pid}" in s for s in said), (attempt, said)
            winners[0].stdin.write("release\n")
            winners[0].stdin.flush()
            assert winners[0].stdout.readline().strip() == "done"
            pid = winners[0].pid
            assert (folder / "mission.npz").read_text() == f"mission of {pid}\n"
            assert (folder / "report.json").read_text() == f"report of {pid}\n"
            files = json.loads((folder / MANIFEST).read_text())["files"]
            assert files == {n: sha(folder / n) for n in ("mission.npz", "report.json")}
            assert sorted(p.name for p in folder.iterdir()) == [MANIFEST, "mission.npz",
                                                                "report.json"]
    finally:
        for racer in racers:
            racer.stdin.close()
            racer.wait(timeout=60)


def test_a_stale_lock_is_taken_over_whatever_pid_it_names(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK).write_text("1 2020-01-01 00:00:00\n")  # pid 1 is alive: a reboot, a container
    done = qnav("fly", WINDOW, "--iterations", "300", "--out", str(out), "--force", "--no-plots")
    assert done.returncode == 0, done.stderr
    assert not (out / LOCK).exists()
    (out / LOCK).unlink(missing_ok=True)
    (out / LOCK).mkdir()  # not a lock at all: the message names what to remove
    one_error_line(qnav("fly", WINDOW, "--iterations", "100", "--out", str(out), "--force"),
                   f"{out / LOCK} is a directory, not qnav's lock: remove it")


@pytest.mark.parametrize(("kind", "command", "flag"), [
    ("null", "plan", "--force"), ("fifo", "plan", "--force"),
    ("zero", "bench", "--resume"), ("fifo", "bench", "--resume"), ("fifo", "bench", "--force"),
    ("fifo", "export", "--force"),
])
def test_an_output_that_is_not_a_regular_file_is_refused(tmp_path, kind, command, flag):
    target = tmp_path / "target"
    if kind == "fifo":
        make_fifo(target)
    else:
        make_device(target, 3 if kind == "null" else 5)
    mode = os.lstat(target).st_mode
    args = {"plan": ["plan", WINDOW, "--out", str(target)],
            "bench": ["bench", WINDOW, "--seeds", "1", "--iterations", "100", "--out", str(target)],
            "export": ["export", WINDOW, "--crazyflie", str(target)]}[command]
    one_error_line(qnav_bounded(*args, flag), "not a regular file")
    assert os.lstat(target).st_mode == mode  # the node is still there, as it was


def test_check_output_file_refuses_what_is_not_a_regular_file(tmp_path):
    make_fifo(tmp_path / "fifo")
    with pytest.raises(OutputError, match="fifo is a FIFO, not a regular file"):
        check_output_file(tmp_path / "fifo", force=True)
    with pytest.raises(OutputError, match="empty output path"):
        check_output_file("", force=True)


@pytest.mark.parametrize("args", [
    ["plan", WINDOW, "--out", ""], ["fly", WINDOW, "--out", ""],
    ["bench", WINDOW, "--out", ""], ["export", WINDOW, "--crazyflie", ""],
])
def test_an_empty_output_path_is_refused_as_the_empty_map_is(tmp_path, args):
    done = qnav_bounded(*args, "--iterations", "100", cwd=tmp_path)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    assert done.stderr.rstrip("\n").split("\n")[-1].endswith("'': empty output path"), done.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_at_the_lock_is_one_line_and_leaves_nothing(full_disk):
    fill_disk(full_disk)
    before = sorted(p.name for p in full_disk.iterdir())
    one_error_line(qnav_bounded("fly", WINDOW, "--iterations", "100", "--out",
                                str(full_disk / "out")), "No space left on device")
    assert sorted(p.name for p in full_disk.iterdir()) == before


def test_export_never_writes_over_the_mission_it_reads(tmp_path):
    ex = tmp_path / "ex"
    assert qnav("fly", WINDOW, "--iterations", "300", "--out", str(ex), "--no-plots"
                ).returncode == 0
    before = snapshot(ex)
    for flag, name in (("--crazyflie", "mission.npz"), ("--tello", "report.json"),
                       ("--crazyflie", MANIFEST)):
        one_error_line(qnav("export", str(ex), flag, str(ex / name), "--force"),
                       "this run's input")
    assert snapshot(ex) == before
    done = qnav("fly", WINDOW, "--iterations", "300", "--out", str(ex), "--force", "--no-plots")
    assert done.returncode == 0, done.stderr  # still qnav's folder


def test_an_adding_run_keeps_the_folder_and_its_manifest_and_undoes_only_itself(tmp_path):
    """``OutputFolder(adding=True)`` (qnav view into a mission's folder): the other run's files
    and manifest entries stay; a run that does not finish leaves the folder as it found it."""
    folder = tmp_path / "mission"
    with OutputFolder(folder, ["report.json", "mission.npz"]) as first:
        first.write_text("mission.npz", "arrays\n")
        first.write_text("report.json", "report\n")
        first.finish()
    (folder / "notes.txt").write_text("the user's own\n")
    before = snapshot(folder)
    with pytest.raises(RuntimeError), OutputFolder(folder, ["page.html"], adding=True) as adding:
        adding.write_text("page.html", "half a page\n")
        raise RuntimeError("interrupted")
    assert snapshot(folder) == before
    with OutputFolder(folder, ["page.html"], adding=True) as adding:
        adding.write_text("page.html", "page\n")
        adding.finish()
    files = json.loads((folder / MANIFEST).read_text())["files"]
    assert set(files) == {"report.json", "mission.npz", "page.html"}
    with pytest.raises(OutputError, match="page.html exists; pass --force"):
        OutputFolder(folder, ["page.html"], adding=True).open()
    with OutputFolder(folder, ["report.json", "mission.npz", "page.html"], force=True):
        assert sorted(p.name for p in folder.iterdir()) == [LOCK, "notes.txt"]  # all qnav's
    with pytest.raises(OutputError, match="no such folder"):
        OutputFolder(tmp_path / "none", ["page.html"], adding=True).open()
