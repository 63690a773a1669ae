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
                              stderr=subprocess.PIPE, text=True)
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
