"""The command line as a careless user drives it: random option vectors for ``qnav check``,
``qnav plan`` and ``qnav fly`` (garbage values included) on randomly broken maps.

Whatever the input, the CLI must end in one of its documented exit codes (0, 2, 3, 4, 130),
say at most one ``error:`` line (argparse's ``usage:`` line aside), never show a traceback, and
never touch a file outside its ``--out`` (the map it read least of all). A run that succeeds
leaves a readable result: ``report.json`` (fly) or the plan file (plan).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

EXIT_CODES = {0, 2, 3, 4, 130}
BASE_MAP = "boundary 0 0 0 10 10 5\nblock 4 0 0 5 6 5\nstart 1 1 1\ngoal 9 9 1\n"
BASE_JSON = {"bounds": {"extents": [0, 10, 0, 10, 0, 5]},
             "blocks": [{"extents": [4, 5, 0, 6, 0, 5], "color": [0.5, 0.5, 0.5]}],
             "start": [1, 1, 1], "goal": [9, 9, 1]}

# ----------------------------------------------------------------------------- values

JUNK = ["١", "１", "1_0", "", " 1", "1 ", "abc", "0x10", "1e", "1,5", "½", "\u00a0", "NaN",
        "Infinity", "-inf", "+", "-", "--", "1e999", "9" * 400, "1.2.3", "٣.٥"]
SPECIAL = ["nan", "inf", "-inf", "1e308", "-1e308", "-1e-3", "1e-3", "0", "-0", "5e-324", "1e6",
           "-1", "1e+16"]
junk = st.sampled_from(JUNK + SPECIAL)


def fmt(x: float) -> str:
    return repr(float(x))


def careless(sane: st.SearchStrategy, slow=None) -> st.SearchStrategy:
    """Mostly a sane value, else any float or junk; ``slow(x)`` True drops the valid values that
    would only make the run long (a 1 mm step, a 1 cm/s speed limit), not wrong."""
    floats = st.floats().filter(lambda x: not (slow and slow(x))).map(fmt)
    return st.one_of(sane, sane, sane, sane, floats,
                     junk.filter(lambda s: not (slow and _is_slow(s, slow))))


def _is_slow(text: str, slow) -> bool:
    try:
        return slow(float(text))
    except ValueError:
        return False


coord = st.one_of(st.floats(-1, 11).map(fmt), st.integers(0, 10).map(str))
point = st.tuples(careless(coord), careless(coord), careless(coord)).map(list)
whole = st.one_of(st.integers(0, 1000).map(str), st.integers(0, 1000).map(str),
                  st.integers(-3, 2**31 + 3).map(str),
                  st.sampled_from(["-1", "2147483647", "2147483648", "10" * 30, "1.0", "1e3", "١",
                                   "+5", " 7", ""]))
VALUES = {
    "--start": point,
    "--goal": point,
    "--margin": careless(st.sampled_from(["auto", "0", "0.1", "0.25", "0.4", "2", "100"])).map(
        lambda v: [v]),
    "--step": careless(st.floats(0.1, 3).map(fmt), slow=lambda x: 0 < x < 0.1).map(lambda v: [v]),
    "--time-budget": careless(st.floats(0.01, 1).map(fmt), slow=lambda x: 1 < x <= 3600).map(
        lambda v: [v]),
    "--iterations": st.one_of(st.integers(1, 200).map(str),
                              st.sampled_from(["0", "-5", "1e2", "10000001", "١٠", "", "1.5"])).map(
        lambda v: [v]),
    "--seed": whole.map(lambda v: [v]),
    "--v-max": careless(st.floats(0.5, 30).map(fmt), slow=lambda x: 0 < x < 0.5).map(lambda v: [v]),
    "--a-max": careless(st.floats(1, 50).map(fmt), slow=lambda x: 0 < x < 1).map(lambda v: [v]),
    "--wind": st.tuples(*[careless(st.floats(-3, 3).map(fmt))] * 3).map(list),
    "--gusts": careless(st.floats(0, 2).map(fmt)).map(lambda v: [v]),
    "--drone": st.sampled_from(["tello", "crazyflie"] * 3 + ["Tello", "dji", "", "crazyflie "]).map(
        lambda v: [v]),
    "--planner": st.sampled_from(["informed", "rrtstar", "rrtconnect"] * 3 + ["rrt", "RRTSTAR", ""]).map(
        lambda v: [v]),
    "--yaw": st.sampled_from(["constant", "follow"] * 3 + ["spin", "90"]).map(lambda v: [v]),
    "--strict": st.just([]),
}
COMMON = ["--start", "--goal", "--margin", "--strict"]
PLANNING = ["--planner", "--step", "--time-budget", "--iterations", "--seed"]
ACCEPTS = {
    "check": COMMON + ["--drone"],
    "plan": COMMON + PLANNING,
    "fly": list(VALUES),
}


@st.composite
def option_vector(draw, command: str) -> list[str]:
    """Flags the command takes (now and then one it does not), in any order, some repeated;
    mostly with a small ``--iterations`` first, so that the run stays short."""
    own = st.sampled_from(ACCEPTS[command])
    flags = draw(st.lists(st.one_of(own, own, own, st.sampled_from(list(VALUES))), max_size=5))
    argv = ["--iterations", draw(st.integers(1, 200).map(str))] if (
        command != "check" and draw(st.integers(0, 4))) else []
    for flag in flags:
        argv += [flag, *draw(VALUES[flag])]
    return argv


# ----------------------------------------------------------------------------- maps


def _index(draw, items) -> int:
    return draw(st.integers(0, max(len(items) - 1, 0)))


def _delete(draw, lines):
    if lines:
        del lines[_index(draw, lines)]
    return lines


def _duplicate(draw, lines):
    if lines:
        i = _index(draw, lines)
        lines.insert(i, lines[i])
    return lines


def _swap(draw, lines):
    if len(lines) > 1:
        i, j = _index(draw, lines), _index(draw, lines)
        lines[i], lines[j] = lines[j], lines[i]
    return lines


def _replace_token(draw, lines):
    if lines:
        i = _index(draw, lines)
        tokens = lines[i].split(" ")
        tokens[_index(draw, tokens)] = draw(st.one_of(junk, st.sampled_from(
            ["Block", "BOUNDARY", "margin", "#", "1e300", "-1e300", "1e6", "-1e6", "999999"])))
        lines[i] = " ".join(tokens)
    return lines


def _swap_corners(draw, lines):
    boxes = [i for i, line in enumerate(lines) if line.split()[:1] in (["boundary"], ["block"])]
    if boxes:
        i = draw(st.sampled_from(boxes))
        tokens = lines[i].split()
        if len(tokens) >= 7:
            axis = draw(st.integers(1, 3))
            tokens[axis], tokens[axis + 3] = tokens[axis + 3], tokens[axis]
        lines[i] = " ".join(tokens)
    return lines


def _append(draw, lines):
    extra = draw(st.sampled_from([
        "margin 0.3", "margin -1", "margin nan", "margin auto", "block 0 0 0 1e300 1e300 1e300",
        "block 0 0 0 10 10 5", "boundary 0 0 0 1e6 1e6 1e6", "start 0 0 0", "goal 10 10 5",
        "block 1 1 1 2 2 2 300 0 0", "goal 9 9 1 extra", "  # a comment", "\t", "start 1 1"]))
    lines.insert(_index(draw, lines + [""]), extra)
    return lines


LINE_MUTATIONS = [_delete, _duplicate, _swap, _replace_token, _swap_corners, _append]


def _truncate(draw, data: bytes) -> bytes:
    return data[:draw(st.integers(0, len(data)))]


def _insert(draw, data: bytes) -> bytes:
    i = draw(st.integers(0, len(data)))
    bad = draw(st.sampled_from([b"\x00", b"\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\x80\x00"]))
    return data[:i] + bad + data[i:]


def _bom_or_crlf(draw, data: bytes) -> bytes:
    return draw(st.sampled_from([b"\xef\xbb\xbf" + data, data.replace(b"\n", b"\r\n"),
                                 data.replace(b"\n", b"\r"), data.rstrip(b"\n")]))


BYTE_MUTATIONS = [_truncate, _insert, _bom_or_crlf]


def _json_key_mutation(draw, world: dict) -> dict:
    key = draw(st.sampled_from(["bounds", "blocks", "start", "goal", "margin"]))
    value = draw(st.sampled_from([None, "abc", 5, [], {}, [1, 2], True, [float("nan")] * 6,
                                  [1e308] * 6, [1e400] * 3, {"extents": [0, 10, 0, 10, 0]},
                                  {"extents": [10, 0, 0, 10, 0, 5]}, [{"extents": "x"}],
                                  [{"extents": [1, 2, 1, 2, 1, 2], "color": [2, 0, 0]}]]))
    if draw(st.booleans()):
        world.pop(key, None)
    else:
        world[key] = value
    return world


def _json_extra(draw, world: dict) -> dict:
    """Keys qnav does not read: at the top level, and a block's name."""
    world[draw(st.sampled_from(["resolution", "expected_path_length", "notes"]))] = 0.1
    blocks = world.get("blocks")
    if draw(st.booleans()) and isinstance(blocks, list):
        world["blocks"] = [{**b, "name": "wall"} if isinstance(b, dict) else b for b in blocks]
    return world


def _json_text(draw, world) -> str:
    text = json.dumps(world)
    if draw(st.booleans()):  # a key given twice in one object
        key = draw(st.sampled_from(['"start": ', '"bounds": ', '"extents": ', '"goal": ']))
        text = text.replace(key, f"{key}[2, 2, 2], {key}", 1)
    if draw(st.booleans()):
        text = draw(st.sampled_from([f"[{text}]", text.replace("10", "1e400", 1),
                                     text.replace("9", "\u0669", 1), text + " {}"]))
    return text


@st.composite
def broken_map(draw) -> tuple[str, bytes]:
    """A file name and the bytes of a small valid map after 0-3 random mutations."""
    if draw(st.integers(0, 3)) == 0:
        world = json.loads(json.dumps(BASE_JSON))
        for _ in range(draw(st.integers(0, 2))):
            world = draw(st.sampled_from([_json_key_mutation, _json_extra]))(draw, world)
        data = _json_text(draw, world).encode()
        name = draw(st.sampled_from(["map.json", "report.json", "map.txt", "plan.json"]))
    else:
        lines = BASE_MAP.splitlines()
        for _ in range(draw(st.sampled_from([0, 0, 1, 1, 2, 3]))):
            lines = draw(st.sampled_from(LINE_MUTATIONS))(draw, lines)
        data = ("\n".join(lines) + "\n").encode()
        name = draw(st.sampled_from(["map.txt", "map.txt", "map.txt", "map", "MAP.TXT"]))
    if draw(st.integers(0, 3)) == 0:
        data = draw(st.sampled_from(BYTE_MUTATIONS))(draw, data)
    return name, data


# ----------------------------------------------------------------------------- running


@dataclass
class Case:
    command: str
    map_file: tuple[str, bytes] | None
    options: list[str]
    out: str
    """``fresh`` (a new path in the folder), ``folder`` (the folder holding the map) or ``map``
    (the map file itself)."""
    force: bool


@st.composite
def cases(draw) -> Case:
    command = draw(st.sampled_from(["check", "plan", "fly"]))
    map_file = draw(st.one_of(broken_map(), broken_map(), broken_map(), st.none()))
    out = draw(st.sampled_from(["fresh"] * 8 + ["folder", "map"]))
    return Case(command, map_file, draw(option_vector(command)), out, draw(st.booleans()))


def snapshot(root: Path) -> dict[str, tuple]:
    """Every path under ``root``: files by size, mtime and content hash, links by target,
    folders by existence (a folder's mtime changes when --out is made in it)."""
    out: dict[str, tuple] = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(folder, name)
            rel = str(path.relative_to(root))
            if path.is_symlink():
                out[rel] = ("link", os.readlink(path))
            elif path.is_dir():
                out[rel] = ("dir",)
            else:
                st_ = path.stat()
                out[rel] = ("file", st_.st_size, st_.st_mtime_ns,
                            hashlib.sha256(path.read_bytes()).hexdigest())
    return out


def outside(snap: dict[str, tuple], out: Path, root: Path) -> dict[str, tuple]:
    """The entries of ``snap`` that are not ``out`` nor under it."""
    rel = str(out.relative_to(root)) if out != root else ""
    if not rel:
        return {}
    return {k: v for k, v in snap.items() if k != rel and not k.startswith(rel + os.sep)}


def argv_of(case: Case, root: Path) -> tuple[list[str], Path, Path | None]:
    """The command line, the --out path and the map's path."""
    map_path = None
    argv = [case.command]
    if case.map_file is not None:
        map_path = root / case.map_file[0]
        map_path.write_bytes(case.map_file[1])
        argv.append(str(map_path))
    fresh = root / ("plan.out.json" if case.command == "plan" else "out")
    out = {"fresh": fresh, "folder": root, "map": map_path or fresh}[case.out]
    if case.command == "check":  # no --out: nothing at all may change
        out = fresh
    argv += case.options
    if case.command != "check":
        argv += ["--out", str(out)] + (["--force"] if case.force else [])
    if case.command == "fly":
        argv.append("--no-plots")
    return argv, out, map_path


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines()
            if "error:" in line and not line.lstrip().startswith("usage:")]


def check_result(case: Case, proc: subprocess.CompletedProcess, out: Path) -> None:
    """The properties of one run's exit code, stderr, stdout and result file."""
    where = f"exit {proc.returncode}, stderr:\n{proc.stderr[-3000:]}"
    assert proc.returncode in EXIT_CODES, where
    assert len(error_lines(proc.stderr)) <= 1, where
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, where
    if proc.returncode != 0 or not out.exists() or case.command == "check":
        return
    result = out / "report.json" if case.command == "fly" else out
    if case.command == "fly" and out.is_dir() and not result.exists():
        raise AssertionError(f"{out} exists after a successful fly but has no report.json; {where}")
    if result.is_file():
        assert isinstance(json.loads(result.read_text()), dict), where


def run_case(case: Case) -> None:
    with tempfile.TemporaryDirectory(prefix="qnav-cli-prop-") as tmp:
        root = Path(tmp)
        argv, out, map_path = argv_of(case, root)
        before = snapshot(root)
        proc = subprocess.run([sys.executable, "-m", "qnav_core.cli", *argv], capture_output=True,
                              text=True, timeout=120, cwd=root)
        after = snapshot(root)
        check_result(case, proc, out)
        assert outside(after, out, root) == outside(before, out, root), (
            f"files outside --out changed: exit {proc.returncode}, stderr:\n{proc.stderr[-2000:]}")
        if map_path is not None:
            rel = str(map_path.relative_to(root))
            assert after.get(rel) == before[rel], f"the map {map_path} was modified or removed"


VALID = BASE_MAP.encode()


@settings(max_examples=60, deadline=None, phases=[Phase.explicit, Phase.generate],
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(cases())
@example(Case("check", ("map.txt", VALID), [], "fresh", False))
@example(Case("plan", ("map.txt", VALID), ["--iterations", "50"], "map", True))
@example(Case("fly", ("report.json", VALID), ["--iterations", "50"], "folder", True))
@example(Case("fly", ("map.txt", VALID), ["--iterations", "50", "--margin", "auto"], "folder", True))
@example(Case("fly", ("map.txt", VALID[:30] + b"\x00\xff" + VALID[30:]), ["--iterations", "5"],
              "fresh", False))
@example(Case("plan", ("map.json", json.dumps(BASE_JSON).replace('"start": ', '"start": [2, 2, 2],'
                                                                 ' "start": ', 1).encode()),
              ["--strict", "--iterations", "20"], "fresh", False))
@example(Case("fly", ("map.txt", VALID), ["--iterations", "20", "--start", "١", "1", "1",
                                          "--goal", "9", "9", "-1e-3", "--seed", "-1"],
              "fresh", False))
def test_a_careless_user_never_sees_a_traceback_or_loses_a_file(case):
    """Random ``check``/``plan``/``fly`` option vectors (garbage values included) on randomly
    broken maps: exit code 0, 2, 3, 4 or 130; at most one ``error:`` line; no traceback; no file
    outside ``--out`` changed (the map never); a successful run's JSON parses."""
    run_case(case)


def test_the_error_line_counter_ignores_usage():
    text = "usage: qnav fly [-h] [--out DIR]\nqnav fly: error: argument --seed: bad\n"
    assert error_lines(text) == ["qnav fly: error: argument --seed: bad"]
