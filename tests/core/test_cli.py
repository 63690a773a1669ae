"""The command line: one-line summaries, one-line errors with exit code 2, never a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest

from qnav_core import __version__
from qnav_core.base.resources import bundled_maps, default_map_path
from qnav_core.cli.commands import main


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "qnav_core.cli", *args], capture_output=True, text=True, timeout=60
    )


def test_version_and_help():
    out = run("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"qnav {__version__}"
    for args in (["--help"], ["check", "--help"]):
        out = run(*args)
        assert out.returncode == 0 and "usage: qnav" in out.stdout


def test_check_default_map(capsys):
    assert main(["check"]) == 0
    lines = capsys.readouterr().out.strip().split("\n")
    assert lines[0].startswith(str(default_map_path())) and "margin 0.25 m" in lines[0]
    assert lines[1:] == ["start (1, 1, 1): free", "goal (19, 19, 2): free"]  # one line a point


def test_seven_bundled_maps_check_clean(capsys):
    names = {p.stem for p in bundled_maps()}
    assert {"forest", "maze", "window", "building", "slalom", "corridor", "city"} <= names
    for path in bundled_maps():
        assert main(["check", str(path)]) == 0
        out = capsys.readouterr().out
        assert "start" in out and "goal" in out and "free" in out


def test_city_has_a_thousand_blocks(capsys):
    main(["check", str(default_map_path().parent / "city.txt")])
    blocks = int(capsys.readouterr().out.split(" blocks")[0].rsplit(" ", 1)[1])
    assert blocks >= 1000


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("boundary 0 0 0 1 1 1\nblock 0 0 0 1 1\n", "bad.txt:2: block needs 6 numbers"),
        ("boundary 0 0 0 10 10 10\nblock 4 4 4 6 6 6\nstart 5 5 5\n",
         "start (5, 5, 5) is inside block 0 (line 2)"),
        ("boundary 0 0 0 10 10 10\ngoal 11 5 5\n", "outside the boundary (0, 0, 0)-(10, 10, 10) by 1 m"),
        ("boundary 0 0 0 0.4 1 1\n", "leaves no free space"),
    ],
)
def test_check_errors_are_one_line(tmp_path, content, needle):
    path = tmp_path / "bad.txt"
    path.write_text(content)
    out = run("check", str(path))
    assert out.returncode == 2
    assert needle in out.stderr
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr


def test_check_start_in_margin_is_reported(tmp_path, capsys):
    path = tmp_path / "m.txt"
    path.write_text("boundary 0 0 0 10 10 10\nblock 4 4 0 6 6 10\n")
    assert main(["check", str(path), "--start", "3.9", "5", "5", "--goal", "9", "9", "9"]) == 0
    assert ("start (3.9, 5, 5) 0.1 m from block 0 (line 2), inside the 0.28 m margin: leaves it"
            " along the shortest straight way, 0.210 m to (3.69, 5, 5)") in capsys.readouterr().out


def test_missing_file_and_bad_arguments(tmp_path):
    out = run("check", str(tmp_path / "none.txt"))
    assert out.returncode == 2 and "no such file" in out.stderr and "Traceback" not in out.stderr
    out = run("check", "--margin", "-1")
    assert out.returncode == 2 and "--margin: -1 is outside 0 <= margin" in out.stderr


def test_a_reader_that_leaves_early_gets_no_traceback():
    """``qnav check | head -1``: the pipe's reader is gone before qnav prints (closed here at
    once; qnav takes far longer to start); qnav ends as a program whose pipe ended does, 141
    (128 + SIGPIPE), with nothing on stderr."""
    done = subprocess.Popen([sys.executable, "-m", "qnav_core.cli", "check", str(default_map_path())],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    done.stdout.close()
    _, err = done.communicate(timeout=120)
    assert err.decode() == "" and done.returncode == 141
