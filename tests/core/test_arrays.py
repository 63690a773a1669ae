"""``MissionArrays``: built from a real mission it is exactly the file qnav wrote before it existed
(``reference_arrays``, that writer's logic restated here), it survives save and load bit for bit,
and every broken file is refused with one line naming the file and the broken item."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from qnav_core.base.errors import QnavError
from qnav_core.base.resources import maps_dir
from qnav_core.mission.arrays import PARTS, MissionArrays, MissionArraysError
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.world.maps import Map


@pytest.fixture(scope="module")
def mission():
    m = run_mission(maps_dir() / "window.txt", MissionOptions.of(iterations=300, time_budget=None))
    assert m.status == "success"
    return m


def reference_arrays(m) -> dict:
    """``Mission.arrays()`` as it was before ``MissionArrays`` (qnav 0.x), independent of it."""
    out = {}
    margin = m.report.margin_m
    out.update(boundary=m.map.boundary, blocks=m.map.blocks, colors=m.map.colors,
               margin=np.array(np.nan if margin is None else margin))
    if m.map.start is not None and m.map.goal is not None:
        out.update(start=m.map.start, goal=m.map.goal)
    if m.plan is not None:
        out.update(tree_nodes=m.plan.tree_nodes, tree_parents=m.plan.tree_parents,
                   waypoints_raw=m.plan.waypoints_raw)
        out["waypoints"] = m.trajectory.waypoints if m.trajectory is not None else m.plan.waypoints
    if m.trajectory is not None:
        samples = m.trajectory.sample(100.0)
        out.update(t_des=samples.t, pos_des=samples.pos, vel_des=samples.vel, acc_des=samples.acc,
                   yaw_des=samples.yaw, knots=m.trajectory.knots, coeffs=m.trajectory.coeffs,
                   yaw_knots=m.trajectory.yaw_profile.values)
    if m.flight is not None:
        f = m.flight
        out.update(t=f.t, pos=f.pos, vel=f.vel, quat=f.quat, omega=f.omega,
                   rotor_speeds=f.rotor_speeds)
    return out


@pytest.fixture(scope="module")
def good(mission):
    return reference_arrays(mission)


def from_mission(m) -> MissionArrays:
    return MissionArrays.from_parts(m.map, m.report.margin_m, m.plan, m.trajectory, m.flight)


def assert_same(got: dict, want: dict) -> None:
    assert list(got) == list(want)
    for key in want:
        assert got[key].dtype == want[key].dtype, key
        assert got[key].shape == want[key].shape, key
        assert np.array_equal(got[key], want[key], equal_nan=True), key


def test_from_parts_is_what_the_mission_writes(mission, good):
    arrays = from_mission(mission)
    assert_same(arrays.to_dict(), good)
    assert_same(mission.arrays(), good)
    assert list(good) == [k for part in PARTS.values() for k in part]  # every key, in order
    assert arrays.has_plan and arrays.has_trajectory and arrays.has_flight
    assert arrays.coeffs.shape == (len(arrays.knots) - 1, 3, 8)


def test_save_and_load_round_trip_exactly(mission, good, tmp_path):
    path = tmp_path / "mission.npz"
    from_mission(mission).save(path)
    assert_same(MissionArrays.load(path).to_dict(), good)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission.npz"]  # no *.tmp left
    with np.load(path, allow_pickle=False) as npz:  # a plain npz for any reader
        assert list(npz.files) == list(good)
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # as a plain open() would make it


def test_a_mission_that_stopped_early_has_only_its_parts(tmp_path):
    sealed = tmp_path / "sealed.txt"
    sealed.write_text("boundary 0 0 0 10 10 3\nblock 6 6 0 9 6.2 3\nblock 6 8.8 0 9 9 3\n"
                      "block 6 6 0 6.2 9 3\nblock 8.8 6 0 9 9 3\nstart 1 1 1\ngoal 7.5 7.5 1.5\n")
    stuck = run_mission(sealed, MissionOptions.of(iterations=200, time_budget=None))
    assert stuck.status == "no_path"
    arrays = from_mission(stuck)
    assert_same(arrays.to_dict(), reference_arrays(stuck))
    assert arrays.has_plan and not arrays.has_trajectory and arrays.waypoints.shape == (0, 3)
    arrays.save(tmp_path / "a.npz")
    assert_same(MissionArrays.load(tmp_path / "a.npz").to_dict(), reference_arrays(stuck))
    bad = run_mission(sealed, MissionOptions(), start=(-1.0, 1.0, 1.0))  # outside by 1 m
    assert bad.status == "invalid_input"
    arrays = MissionArrays.from_dict(reference_arrays(bad), "x")
    assert not arrays.has_plan and np.isnan(arrays.margin)  # the margin was never judged
    bare = Map(np.array([0, 0, 0, 4, 4, 2.0]), np.zeros((0, 6)), np.zeros((0, 3)))
    assert list(MissionArrays.from_parts(bare, None).to_dict()) == ["boundary", "blocks", "colors",
                                                                   "margin"]


def test_loading_needs_only_the_npz(mission, tmp_path):
    """The file stands alone: no report.json beside it, nothing of the report inside it."""
    from_mission(mission).save(tmp_path / "first.npz")
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(tmp_path / "first.npz", alone / "whatever.npz")
    arrays = MissionArrays.load(alone / "whatever.npz")
    assert float(arrays.margin) == mission.report.margin_m
    other = MissionArrays.from_parts(mission.map, 0.5, mission.plan, mission.trajectory,
                                     mission.flight)
    assert float(other.margin) == 0.5  # the margin is given, not read from a report


def save_raw(path, arrays: dict) -> None:
    np.savez(path, **arrays)  # numpy's own writer: object arrays pickled, nothing checked


def one_line_naming(err: pytest.ExceptionInfo, source, *items: str) -> None:
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"{source}: "), message
    for item in items:
        assert item in message, (item, message)
    assert isinstance(err.value, QnavError) and not isinstance(err.value, ValueError)


def _without(*keys):
    return lambda d: {k: v for k, v in d.items() if k not in keys}


def _with(key, value):
    return lambda d: {**d, key: value(d) if callable(value) else value}


BROKEN = {
    "missing key": (_without("blocks"), ["blocks"]),
    "half a part": (_without("vel"), ["flight", "vel"]),
    "trajectory without plan": (_without(*PARTS["plan"]), ["trajectory", "plan"]),
    "start without goal": (_without("goal"), ["goal"]),
    "string array": (_with("boundary", np.array(list("abcdef"))), ["boundary", "<U1"]),
    "bool array": (_with("pos", lambda d: d["pos"] > 0), ["pos", "bool"]),
    "float parents": (_with("tree_parents", lambda d: d["tree_parents"] + 0.5), ["tree_parents"]),
    "blocks not (B, 6)": (_with("blocks", lambda d: d["blocks"][:, :5]), ["blocks", "(4, 5)",
                                                                         "(B, 6)"]),
    "boundary not (6,)": (_with("boundary", lambda d: d["boundary"][:4]), ["boundary", "(6,)"]),
    "colors not one per block": (_with("colors", lambda d: d["colors"][:-1]), ["colors", "B = 4"]),
    "coeffs not (M, 3, 8)": (_with("coeffs", lambda d: d["coeffs"].transpose(0, 2, 1)),
                             ["coeffs", "(M, 3, 8)"]),
    "knots not M + 1": (_with("knots", lambda d: d["knots"][:-1]), ["coeffs", "knots"]),
    "a waypoint per knot": (_with("waypoints", lambda d: d["waypoints"][:-1]), ["waypoints",
                                                                               "knot"]),
    "flight lengths differ": (_with("quat", lambda d: d["quat"][:-1]), ["quat", "from t"]),
    "tree_parents length": (_with("tree_parents", lambda d: d["tree_parents"][:-2]),
                            ["tree_parents", "from tree_nodes"]),
    "tree_parents range": (_with("tree_parents", lambda d: np.r_[d["tree_parents"][:-1], 10**6]),
                           ["tree_parents", "1000000"]),
    "NaN in boundary": (_with("boundary", lambda d: np.r_[np.nan, d["boundary"][1:]]),
                        ["boundary", "non-finite"]),
    "inf in coeffs": (_with("coeffs", lambda d: np.where(d["coeffs"] == d["coeffs"].max(), np.inf,
                                                         d["coeffs"])), ["coeffs", "non-finite"]),
    "NaN in pos": (_with("pos", lambda d: np.where(np.arange(len(d["pos"]))[:, None] == 7, np.nan,
                                                   d["pos"])), ["pos", "(7, 0)"]),
    "boundary inside out": (_with("boundary", lambda d: d["boundary"][[3, 4, 5, 0, 1, 2]]),
                            ["boundary", "not below"]),
    "negative margin": (_with("margin", np.array(-1.0)), ["margin"]),
    "knots backwards": (_with("knots", lambda d: d["knots"][::-1]), ["knots", "time order"]),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_arrays_are_refused_naming_the_item(good, tmp_path, case):
    change, items = BROKEN[case]
    broken = change(dict(good))
    with pytest.raises(MissionArraysError) as err:
        MissionArrays.from_dict(broken, "some.npz")
    one_line_naming(err, "some.npz", *items)
    path = tmp_path / "mission.npz"
    save_raw(path, broken)
    with pytest.raises(MissionArraysError) as err:
        MissionArrays.load(path)
    one_line_naming(err, path, *items)


def test_an_object_array_is_never_unpickled(good, tmp_path):
    path = tmp_path / "mission.npz"
    nodes = np.empty(len(good["tree_nodes"]), dtype=object)
    nodes[:] = [tuple(row) for row in good["tree_nodes"]]
    save_raw(path, {**good, "tree_nodes": nodes})
    with pytest.raises(MissionArraysError) as err:
        MissionArrays.load(path)
    one_line_naming(err, path, "tree_nodes", "object")
    with pytest.raises(MissionArraysError) as err:
        MissionArrays.from_dict({**good, "tree_nodes": nodes}, "d")
    one_line_naming(err, "d", "tree_nodes", "object")


def test_broken_files_are_refused_in_one_line(good, tmp_path):
    whole = tmp_path / "whole.npz"
    np.savez_compressed(whole, **good)
    data = whole.read_bytes()
    cases = {
        "truncated.npz": (data[: len(data) // 2], ["truncated"]),
        "cut_short.npz": (data[:-30], ["truncated"]),
        "empty.npz": (b"", ["empty"]),
        "text.npz": (b"not a directory, not an npz\n", ["not a mission.npz", "zip"]),
    }
    for name, (content, items) in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(MissionArraysError) as err:
            MissionArrays.load(tmp_path / name)
        one_line_naming(err, tmp_path / name, *items)
    damaged = bytearray(data)
    damaged[len(data) // 2 : len(data) // 2 + 64] = bytes(64)  # inside a member: central directory intact
    (tmp_path / "damaged.npz").write_bytes(bytes(damaged))
    with pytest.raises(MissionArraysError) as err:
        MissionArrays.load(tmp_path / "damaged.npz")
    one_line_naming(err, tmp_path / "damaged.npz", "damaged")
    np.save(tmp_path / "single.npy", good["boundary"])
    for path, items in ((tmp_path / "single.npy", ["not a mission.npz"]),
                        (tmp_path / "nowhere.npz", ["no such file"]),
                        (tmp_path, ["not a file"])):
        with pytest.raises(MissionArraysError) as err:
            MissionArrays.load(path)
        one_line_naming(err, path, *items)


def test_a_failed_save_keeps_the_old_file(mission, good, tmp_path, monkeypatch):
    arrays = from_mission(mission)
    missing = tmp_path / "no" / "such" / "mission.npz"
    with pytest.raises(MissionArraysError) as err:
        arrays.save(missing)
    one_line_naming(err, missing, "cannot write")
    assert not (tmp_path / "no").exists()

    path = tmp_path / "mission.npz"
    path.write_bytes(b"the old file")

    def full_disk(handle, **_):
        handle.write(b"PK\x03\x04 half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", full_disk)
    with pytest.raises(MissionArraysError, match="No space left"):
        arrays.save(path)
    monkeypatch.undo()
    assert path.read_bytes() == b"the old file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission.npz"]

    def no_rename(src, dst):
        raise OSError(1, "Operation not permitted")

    monkeypatch.setattr(os, "replace", no_rename)
    with pytest.raises(MissionArraysError, match="not permitted"):
        arrays.save(path)
    monkeypatch.undo()
    assert path.read_bytes() == b"the old file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission.npz"]

    arrays.save(path)  # and a good save replaces it
    assert_same(MissionArrays.load(path).to_dict(), good)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root writes into read-only folders")
def test_saving_into_a_read_only_folder_keeps_the_old_file(mission, tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    path = folder / "mission.npz"
    path.write_bytes(b"the old file")
    folder.chmod(0o555)
    try:
        with pytest.raises(MissionArraysError, match="cannot write"):
            from_mission(mission).save(path)
        assert path.read_bytes() == b"the old file"
        assert [p.name for p in folder.iterdir()] == ["mission.npz"]
    finally:
        folder.chmod(0o755)


def test_ints_are_read_as_floats_and_unknown_keys_ignored(good):
    hand_made = {**good, "boundary": np.array([0, 0, 0, 10, 10, 3]), "future_key": np.zeros(2)}
    arrays = MissionArrays.from_dict(hand_made, "hand.npz")
    assert arrays.boundary.dtype == np.float64 and "future_key" not in arrays.to_dict()
    without_yaw = {k: v for k, v in good.items() if k != "yaw_knots"}  # files older than the export
    assert MissionArrays.from_dict(without_yaw, "old.npz").yaw_knots is None
