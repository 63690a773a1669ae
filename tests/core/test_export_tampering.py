"""``qnav export`` on a mission folder someone broke: every broken ``mission.npz`` or
``report.json`` ends in exit code 2 with exactly one ``error:`` line that names the file and the
key, no traceback, no hang and no file written; the loader never unpickles.

One small window mission is flown once (``qnav fly``); each case copies its folder and breaks one
thing in the copy.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from qnav_core.base.resources import maps_dir

NPZ = "mission.npz"
REPORT = "report.json"
MARKER = Path(os.environ.get("TMPDIR", "/tmp")) / f"qnav-unpickled-{os.getpid()}"
"""Created if anything ever unpickles the booby-trapped array."""


def qnav(*args: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qnav_core.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> Path:
    """The folder of one successful window mission."""
    folder = tmp_path_factory.mktemp("window") / "mission"
    out = qnav("fly", str(maps_dir() / "window.txt"), "--iterations", "300", "--out", str(folder),
               "--no-plots", timeout=120)
    assert out.returncode == 0, out.stderr
    assert (folder / NPZ).is_file() and (folder / REPORT).is_file()
    return folder


# ----------------------------------------------------------------------------- mission.npz


def arrays_of(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / NPZ, allow_pickle=False) as npz:
        return {key: npz[key] for key in npz.files}


def change_arrays(change: Callable[[dict], None]) -> Callable[[Path], None]:
    """A tampering that rewrites mission.npz with ``change`` applied to its arrays."""

    def tamper(folder: Path) -> None:
        arrays = arrays_of(folder)
        change(arrays)
        np.savez(folder / NPZ, **arrays)

    return tamper


def drop(key: str) -> Callable[[Path], None]:
    return change_arrays(lambda a: a.pop(key))


def setting(key: str, make: Callable[[np.ndarray], np.ndarray]) -> Callable[[Path], None]:
    def change(arrays: dict) -> None:
        arrays[key] = make(arrays[key])

    return change_arrays(change)


def cut(name: str, length: int | float) -> Callable[[Path], None]:
    """Truncate a file to ``length`` bytes (negative: that many short; a float: a fraction)."""

    def tamper(folder: Path) -> None:
        data = (folder / name).read_bytes()
        n = int(len(data) * length) if isinstance(length, float) else length % len(data)
        (folder / name).write_bytes(data[:n])

    return tamper


def write(name: str, data: bytes) -> Callable[[Path], None]:
    return lambda folder: (folder / name).write_bytes(data)


def flip_middle_bytes(folder: Path) -> None:
    data = bytearray((folder / NPZ).read_bytes())
    middle = len(data) // 2
    data[middle:middle + 16] = bytes(b ^ 0xFF for b in data[middle:middle + 16])
    (folder / NPZ).write_bytes(bytes(data))


def rezip(replace: dict[str, bytes], keep: bool = True) -> Callable[[Path], None]:
    """Rewrite the zip: members in ``replace`` get those bytes (others kept, unless not ``keep``)."""

    def tamper(folder: Path) -> None:
        with zipfile.ZipFile(folder / NPZ) as old:
            members = {n: old.read(n) for n in old.namelist()} if keep else {}
        members.update(replace)
        with zipfile.ZipFile(folder / NPZ, "w") as new:
            for name, data in members.items():
                new.writestr(name, data)

    return tamper


class Unpickled:
    """Unpickling this creates ``MARKER``: the proof that a loader ran pickle."""

    def __reduce__(self):
        return (open, (str(MARKER), "w"))


def pickled_array() -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, np.array([Unpickled(), 1.0], dtype=object), allow_pickle=True)
    return buffer.getvalue()


def swap_knots(arrays: dict) -> None:
    knots = arrays["knots"].copy()
    knots[3], knots[4] = knots[4], knots[3]
    arrays["knots"] = knots


def poison(value: float) -> Callable[[np.ndarray], np.ndarray]:
    def make(coeffs: np.ndarray) -> np.ndarray:
        coeffs = coeffs.copy()
        coeffs[2, 1, 3] = value
        return coeffs

    return make


def claims(shape: tuple[int, ...]) -> bytes:
    """An npy member whose header claims ``shape`` of float64 over a few bytes of data."""
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buffer, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return buffer.getvalue() + bytes(64)


def zip_claims_size(member: str, size: int) -> Callable[[Path], None]:
    """Patch the zip's central directory: ``member`` says it unpacks to ``size`` bytes."""

    def tamper(folder: Path) -> None:
        data = bytearray((folder / NPZ).read_bytes())
        at = data.find(b"PK\x01\x02")
        while at >= 0:
            length = int.from_bytes(data[at + 28:at + 30], "little")
            if data[at + 46:at + 46 + length] == member.encode():
                data[at + 24:at + 28] = size.to_bytes(4, "little")
            at = data.find(b"PK\x01\x02", at + 4)
        (folder / NPZ).write_bytes(bytes(data))

    return tamper


def moved(by: tuple[float, float, float], keys: tuple[str, ...]) -> Callable[[Path], None]:
    """Shift ``keys`` (positions; ``coeffs``: the polynomials' constant terms) by ``by`` m."""

    def change(arrays: dict) -> None:
        for key in keys:
            value = arrays[key].copy()
            if key == "coeffs":
                value[:, :, 0] += by
            else:
                value += by
            arrays[key] = value

    return change_arrays(change)


def shift_middle(waypoints: np.ndarray) -> np.ndarray:
    waypoints = waypoints.copy()
    waypoints[len(waypoints) // 2, 1] += 0.3
    return waypoints


POSITIONS = ("coeffs", "start", "goal", "waypoints", "pos_des", "pos")


def block_on_the_path(arrays: dict) -> None:
    middle = arrays["pos_des"][len(arrays["pos_des"]) // 2]
    blocks = arrays["blocks"].copy()
    blocks[0] = [*(middle - 0.05), *(middle + 0.05)]
    arrays["blocks"] = blocks


NPZ_CASES = [
    ("npz truncated to 4 bytes", cut(NPZ, 4), [NPZ]),
    ("npz truncated to 100 bytes", cut(NPZ, 100), [NPZ]),
    ("npz truncated to half", cut(NPZ, 0.5), [NPZ]),
    ("npz one byte short", cut(NPZ, -1), [NPZ]),
    ("npz without its end record", cut(NPZ, -22), [NPZ]),
    ("npz damaged in the middle", flip_middle_bytes, [NPZ]),
    ("npz empty", write(NPZ, b""), [NPZ]),
    ("npz not a zip", write(NPZ, b"this is not a zip archive\n"), [NPZ]),
    ("npz a zip of a text file", rezip({"notes.txt": b"hello\n"}, keep=False), [NPZ, "boundary"]),
    ("npz member not an npy", rezip({"boundary.npy": b"not an npy file"}), [NPZ, "boundary"]),
    *[(f"npz without {key}", drop(key), [NPZ, key])
      for key in ("boundary", "blocks", "knots", "coeffs", "waypoints")],
    ("npz blocks (N, 5)", setting("blocks", lambda b: b[:, :5]), [NPZ, "blocks"]),
    ("npz boundary (5,)", setting("boundary", lambda b: b[:5]), [NPZ, "boundary"]),
    ("npz coeffs of rank 2", setting("coeffs", lambda c: c[:, :, 0]), [NPZ, "coeffs"]),
    ("npz coeffs of rank 4", setting("coeffs", lambda c: c[..., None]), [NPZ, "coeffs"]),
    ("npz knots not increasing", change_arrays(swap_knots), [NPZ, "knots"]),
    ("npz one knot short", setting("knots", lambda k: k[:-1]), [NPZ, "knots"]),
    ("npz one waypoint short", setting("waypoints", lambda w: w[:-1]), [NPZ, "waypoints"]),
    ("npz boundary as strings", setting("boundary", lambda b: b.astype(str)), [NPZ, "boundary"]),
    ("npz knots as bytes", setting("knots", lambda k: k.astype("S")), [NPZ, "knots"]),
    ("npz coeffs an object array", rezip({"coeffs.npy": pickled_array()}), [NPZ, "coeffs"]),
    ("npz NaN in coeffs", setting("coeffs", poison(np.nan)), [NPZ, "coeffs"]),
    ("npz inf in coeffs", setting("coeffs", poison(np.inf)), [NPZ, "coeffs"]),
    ("npz member claiming 7 TiB", rezip({"coeffs.npy": claims((7 * 2**40 // 8,))}),
     [NPZ, "coeffs"]),
    ("npz zip header claiming 4 GiB", zip_claims_size("coeffs.npy", 2**32 - 16), [NPZ, "coeffs"]),
    ("npz coeffs times 1000", setting("coeffs", lambda c: c * 1000), [NPZ, "coeffs", "start"]),
    ("npz start moved", moved((0.5, 0, 0), ("start",)), [NPZ, "start"]),
    ("npz a waypoint moved", setting("waypoints", shift_middle), [NPZ, "coeffs"]),
    ("npz pos_des not the trajectory's", setting("pos_des", lambda p: p * 1.01), [NPZ, "pos_des"]),
    ("npz vel_des not the trajectory's", setting("vel_des", lambda v: v * 2), [NPZ, "vel_des"]),
    ("npz flown pos off the trajectory", setting("pos", lambda p: p + [0, 0, 0.5]), [NPZ, "pos"]),
    ("npz the whole mission moved out of the boundary", moved((100.0, 0, 0), POSITIONS),
     [NPZ, "coeffs", "boundary"]),
    ("npz a block on the path", change_arrays(block_on_the_path), [NPZ, "coeffs", "free space"]),
]

# ----------------------------------------------------------------------------- report.json


def change_report(change: Callable[[dict], object]) -> Callable[[Path], None]:
    """A tampering that rewrites report.json as ``change(report)`` (None: changed in place)."""

    def tamper(folder: Path) -> None:
        report = json.loads((folder / REPORT).read_text())
        changed = change(report)
        (folder / REPORT).write_text(json.dumps(report if changed is None else changed))

    return tamper


def report_with(**values) -> Callable[[Path], None]:
    return change_report(lambda r: r.update(values))


def without(key: str) -> Callable[[Path], None]:
    def change(report: dict) -> None:
        del report[key]

    return change_report(change)


def parameter(key: str, value: object) -> Callable[[Path], None]:
    return change_report(lambda r: r["parameters"].update({key: value}))


def replace_by_folder(name: str) -> Callable[[Path], None]:
    def tamper(folder: Path) -> None:
        (folder / name).unlink()
        (folder / name).mkdir()
        (folder / name / "inside").write_text("x\n")

    return tamper


def link_to_dev_zero(folder: Path) -> None:
    (folder / NPZ).unlink()
    (folder / NPZ).symlink_to("/dev/zero")


REPORT_CASES = [
    ("report truncated", cut(REPORT, 0.5), [REPORT]),
    ("report empty", write(REPORT, b""), [REPORT]),
    ("report nested 100,000 deep", write(REPORT, b"[" * 100_000 + b"]" * 100_000), [REPORT]),
    ("report of 2 MiB", change_report(lambda r: {**r, "notes": ["x" * 2**21]}), [REPORT]),
    ("report not JSON", write(REPORT, b"status: success\n"), [REPORT]),
    ("report a list", write(REPORT, b'[{"status": "success"}]'), [REPORT]),
    ("report a string", write(REPORT, b'"success"'), [REPORT]),
    ("report without status", without("status"), [REPORT, "status"]),
    ("report status collision", report_with(status="collision"), ["collision", "only a successful mission"]),
    ("report without margin_m", without("margin_m"), [REPORT, "margin_m"]),
    *[(f"report margin_m {json.dumps(v)}", report_with(margin_m=v), [REPORT, "margin_m"])
      for v in ("abc", None, True, [1])],
    ("report negative margin_m", report_with(margin_m=-0.25), [REPORT, "margin_m"]),
    ("report unknown drone", report_with(drone="zeppelin"), [REPORT, "drone"]),
    ("report parameters a list", report_with(parameters=["v_max", 2.0]), [REPORT, "parameters"]),
    ("report parameters.v_max a string", parameter("v_max", "fast"), [REPORT, "parameters.v_max"]),
    ("npz a folder", replace_by_folder(NPZ), [NPZ]),
    ("report a folder", replace_by_folder(REPORT), [REPORT]),
    ("npz a link to /dev/zero", link_to_dev_zero, [NPZ]),
]

CASES = NPZ_CASES + REPORT_CASES


def test_there_are_enough_cases():
    assert len(CASES) >= 31 and len({name for name, _, _ in CASES}) == len(CASES)


def export(folder: Path, outs: Path) -> subprocess.CompletedProcess:
    return qnav("export", str(folder), "--crazyflie", str(outs / "OUT.csv"), "--tello",
                str(outs / "OUT.txt"))


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if "error:" in line]


def names(item: str, line: str) -> bool:
    """``item`` (a file name or a key) appears in ``line`` as a whole name (``knots`` is not
    found in ``yaw_knots``, nor ``waypoints`` in ``waypoints_raw``)."""
    return re.search(rf"(?<![\w.]){re.escape(item)}(?![\w])", line) is not None


@pytest.mark.parametrize(("tamper", "items"), [pytest.param(t, i, id=n) for n, t, i in CASES])
def test_a_broken_mission_folder_is_refused_in_one_line(flown, tmp_path, tamper, items):
    """Exit 2, one ``error:`` line naming the broken file and key, no traceback, nothing
    written, nothing unpickled."""
    folder, outs = tmp_path / "copy", tmp_path / "outs"
    shutil.copytree(flown, folder, symlinks=True)
    outs.mkdir()
    MARKER.unlink(missing_ok=True)
    tamper(folder)
    out = export(folder, outs)
    where = f"exit {out.returncode}, stderr:\n{out.stderr}"
    assert not MARKER.exists(), "the loader unpickled mission.npz"
    assert "Traceback" not in out.stderr + out.stdout, where
    assert out.returncode == 2, where
    errors = error_lines(out.stderr)
    assert len(errors) == 1 and errors[0].startswith("qnav export: error: "), where
    for item in items:
        assert names(item, errors[0]), f"{item!r} not named: {errors[0]}"
    assert list(outs.iterdir()) == [], "an output file was written"


def digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_stale_lock_does_not_stop_an_export(flown, tmp_path):
    """A dead run's ``.qnav.lock`` in a sound folder: export only reads, so it works (exit 0),
    and leaves the folder (the lock included) as it was."""
    folder, outs = tmp_path / "copy", tmp_path / "outs"
    shutil.copytree(flown, folder, symlinks=True)
    outs.mkdir()
    (folder / ".qnav.lock").write_text(f"{dead_pid()} 2024-01-01 00:00:00\n")
    before = digest(folder)
    out = export(folder, outs)
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr + out.stdout and not error_lines(out.stderr)
    assert sorted(p.name for p in outs.iterdir()) == ["OUT.csv", "OUT.txt"]
    assert digest(folder) == before


def test_the_name_matcher():
    assert names("knots", "mission.npz: knots: not in time order")
    assert not names("knots", "mission.npz: has yaw_knots but not coeffs")
    assert not names("waypoints", "has waypoints_raw")
    assert names("parameters.v_max", "report.json: parameters.v_max: 'fast'")
    assert not names("v_max", "report.json: parameters.v_max: 'fast'")
