"""Headless renders, both ways: the bpy module (this Python) and a real Blender binary (Debian's
3.4, which CI installs). MP4s are read back by ffprobe/ffmpeg and by Blender's own movie-clip
loader, never trusted from the script's word."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tools import decode_video, needs_tool, subprocess_env

bpy = pytest.importorskip("bpy")

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "render_mission.py"
BATCH = ROOT / "scripts" / "render_batch.py"
WINDOW = ROOT / "maps" / "window.txt"
SIZE = (320, 192)
MISSION = ["--iterations", "300", "--resolution", f"{SIZE[0]}x{SIZE[1]}"]


# Both pass an explicit environment: bpy 5.3, imported by this process, sets OCIO at the C level
# to its own OpenColorIO 2.5 config, which Debian's Blender 3.4 would inherit and abort on.
def run_module(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=600, env=subprocess_env())


def run_blender(*args: str) -> subprocess.CompletedProcess:
    blender = needs_tool("blender")
    return subprocess.run([blender, "-b", "--python-exit-code", "1", "--python", str(SCRIPT),
                           "--", *args], capture_output=True, text=True, timeout=600,
                          env=subprocess_env())


RUNNERS = {"module": run_module, "blender": run_blender}


def probe(mp4: Path) -> dict:
    """Codec, size and the number of frames actually decodable, from ffprobe."""
    out = subprocess.run([needs_tool("ffprobe"), "-v", "error", "-count_frames", "-select_streams",
                          "v:0", "-show_entries", "stream=codec_name,width,height,nb_read_frames",
                          "-of", "json", str(mp4)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)["streams"][0]


def decode(mp4: Path) -> np.ndarray:
    """Every frame as an (n, h, w, 3) uint8 array, decoded by ffmpeg."""
    info = probe(mp4)
    return decode_video(mp4, (info["width"], info["height"]))


def png_pixels(path: Path) -> np.ndarray:
    """An image's RGBA pixels (h, w, 4), loaded by Blender."""
    image = bpy.data.images.load(str(path))
    try:
        pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        return pixels.reshape(image.size[1], image.size[0], 4)
    finally:
        bpy.data.images.remove(image)


@pytest.mark.parametrize("mode", ["module", "blender"])
def test_short_render_writes_stills_and_a_playable_video(mode, tmp_path):
    out = tmp_path / "render"
    frames = (40, 47)  # mid-flight at 4x speed: the drone crosses the view
    done = RUNNERS[mode](str(WINDOW), *MISSION, "--speed", "4", "--camera", "top", "--frames",
                         f"{frames[0]}-{frames[1]}", "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    count = frames[1] - frames[0] + 1
    assert f"video frame {count} of {count}" in done.stderr  # progress, frame by frame
    assert "still 8 of 8" in done.stderr
    stills = sorted(out.glob("*.png"))
    assert [p.stem for p in stills] == [f"{f}_{c}" for f in ("1_inflated", "2_tree", "3_path",
                                                              "4_flown") for c in ("oblique", "top")]
    for still in stills:
        pixels = png_pixels(still)
        assert pixels.shape == (SIZE[1], SIZE[0], 4)
        assert pixels[..., :3].std() > 0.03, still.name  # not a blank image
    # Each figure shows something the others do not.
    oblique = {p.stem: png_pixels(p)[..., :3] for p in stills if "oblique" in p.stem}
    names = sorted(oblique)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            differ = np.abs(oblique[a] - oblique[b]).max(axis=2) > 0.05
            assert differ.sum() >= 10, (a, b, differ.sum())
    mp4 = out / "flight_top.mp4"  # seen from above, the drone is never behind the wall
    info = probe(mp4)
    assert (info["codec_name"], info["width"], info["height"]) == ("h264", *SIZE)
    assert int(info["nb_read_frames"]) == count
    clip = bpy.data.movieclips.load(str(mp4))  # Blender's own reader agrees
    try:
        assert tuple(clip.size) == SIZE and clip.frame_duration == count
    finally:
        bpy.data.movieclips.remove(clip)
    video = decode(mp4).astype(int)
    assert len(video) == count and video.std() > 5
    # The drone moves: frames differ, but only in a small region (the drone and its trail).
    changed = np.abs(video[-1] - video[0]).max(axis=2) > 25
    assert 0 < changed.mean() < 0.05
    assert json.loads((out / "report.json").read_text())["status"] == "success"


def test_chase_camera_cycles_and_from_npz(tmp_path):
    first = tmp_path / "first"
    done = run_module(str(WINDOW), *MISSION, "--no-video", "--out", str(first))
    assert done.returncode == 0, done.stderr[-3000:]
    again = tmp_path / "again"
    done = run_module("--from-npz", str(first / "mission.npz"), "--resolution", "96x64",
                      "--no-stills", "--camera", "chase", "--frames", "1-4", "--engine", "cycles",
                      "--samples", "2", "--out", str(again))
    assert done.returncode == 0, done.stderr[-3000:]
    assert sorted(p.name for p in again.iterdir() if not p.name.startswith(".")) == [
        "flight_chase.mp4"]  # nothing re-flown (the hidden file is qnav's manifest)
    info = probe(again / "flight_chase.mp4")
    assert (info["width"], info["height"], int(info["nb_read_frames"])) == (96, 64, 4)
    assert decode(again / "flight_chase.mp4").std() > 5  # Cycles lit something


def test_a_failed_mission_renders_what_it_has(tmp_path):
    sealed = tmp_path / "sealed.txt"  # the goal inside a closed room: no path
    sealed.write_text("boundary 0 0 0 10 10 3\nblock 6 6 0 9 6.2 3\nblock 6 8.8 0 9 9 3\n"
                      "block 6 6 0 6.2 9 3\nblock 8.8 6 0 9 9 3\nstart 1 1 1\ngoal 7.5 7.5 1.5\n")
    out = tmp_path / "out"
    done = run_module(str(sealed), "--iterations", "200", "--resolution", "64x48", "--out", str(out))
    assert done.returncode == 3  # qnav fly's code for no path
    assert sorted(p.name for p in out.glob("*.png")) == [
        "1_inflated_oblique.png", "1_inflated_top.png", "2_tree_oblique.png", "2_tree_top.png"]
    assert not list(out.glob("*.mp4"))
    assert "ended in no_path (exit 3)" in done.stderr.splitlines()[-1]


BAD_INPUTS = {
    "bad map": (["BAD", "--out", "OUT"], "bad.txt:2: unknown keyword 'blok'"),
    "unwritable out": ([str(WINDOW), "--out", "FILE/sub"], "a_file/sub: cannot create"),
    "unknown engine": ([str(WINDOW), "--engine", "povray", "--out", "OUT"], "invalid choice"),
    "odd resolution": ([str(WINDOW), "--resolution", "101x50", "--out", "OUT"], "must be even"),
    "frames past the end": ([str(WINDOW), *MISSION, "--frames", "1-99999", "--no-stills",
                             "--out", "OUT"], "the flight has frames 1-"),
    "not an npz": (["--from-npz", "FILE", "--out", "OUT"], "not a mission.npz"),
}


# The module runs every case; the binary the two kinds of message (ours, argparse's).
@pytest.mark.parametrize(("mode", "case"), [("module", case) for case in sorted(BAD_INPUTS)]
                         + [("blender", "bad map"), ("blender", "unknown engine")])
def test_bad_input_is_one_line_and_exit_2(mode, case, tmp_path):
    args, expected = BAD_INPUTS[case]
    bad = tmp_path / "bad.txt"
    bad.write_text("boundary 0 0 0 1 1 1\nblok 0 0 0 1 1 1\n")
    a_file = tmp_path / "a_file"
    a_file.write_text("not a directory, not an npz\n")
    subs = {"BAD": str(bad), "OUT": str(tmp_path / "out"), "FILE": str(a_file)}
    args = [subs.get(a, a.replace("FILE", str(a_file))) for a in args]
    done = RUNNERS[mode](*args)
    assert done.returncode == 2, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    ours = [line for line in done.stderr.splitlines() if "error" in line]
    assert len(ours) == 1 and expected in ours[0], done.stderr[-2000:]


def test_batch_continues_past_a_failing_mission(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("boundary 0 0 0 1 1 1\nblok 0 0 0 1 1 1\n")
    out = tmp_path / "batch"
    done = subprocess.run([sys.executable, str(BATCH), str(WINDOW), str(bad), "--seeds", "2",
                           "--jobs", "2", "--out", str(out), "--iterations", "200",
                           "--resolution", "64x48", "--frames", "1-3", "--no-stills"],
                          capture_output=True, text=True, timeout=600, env=subprocess_env())
    assert done.returncode == 1, done.stderr[-3000:]
    assert "2 of 4 rendered, 2 failed" in done.stdout
    for seed in (0, 1):
        assert probe(out / f"window_seed{seed}" / "flight_oblique.mp4")["nb_read_frames"] == "3"
        assert "unknown keyword 'blok'" in (out / f"bad_seed{seed}.log").read_text()
    reports = [json.loads((out / f"window_seed{s}" / "report.json").read_text()) for s in (0, 1)]
    assert [r["seed"] for r in reports] == [0, 1]


def test_render_options_come_back_from_to_argv():
    from blender_addon.render.options import RenderOptions, options_from_argv, render_options

    options = render_options(engine="cycles", samples=3, resolution=(96, 64), fps=24, speed=2.5,
                             camera="top", jobs=2, legacy=True)
    argv = options.to_argv()
    assert argv == ["--engine", "cycles", "--samples", "3", "--resolution", "96x64", "--fps",
                    "24", "--speed", "2.5", "--camera", "top"]  # the pictures' options only
    assert options_from_argv(argv).picture == options.picture
    assert options_from_argv([]) == RenderOptions()
    # The script's parser takes what a chunk worker is given, with the same meaning.
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        import render_mission
    finally:
        sys.path.remove(str(SCRIPT.parent))
    from blender_addon.render.options import options_from_args

    args = render_mission.build_parser().parse_args(["--out", "x", *argv])
    assert options_from_args(args).picture == options.picture


def test_the_video_strategy_follows_the_options():
    from blender_addon.render.options import render_options

    assert render_options().video_strategy() == "windows"
    assert render_options(frame_images=True, frames=(1, 2), jobs=2).video_strategy() == "frames"
    assert render_options(jobs=2, legacy=True).video_strategy() == "chunks"
    assert render_options(scheduler="tcp://127.0.0.1:1").video_strategy() == "chunks"
    for whole in ({"legacy": True}, {"engine": "eevee"}):
        assert render_options(**whole).video_strategy() == "whole", whole
    # A moving camera's frames are rendered whole inside the windows' loop (the overlay burnt in).
    assert render_options(camera="chase").video_strategy() == "windows"


def test_a_split_renders_client_and_tasks_need_no_bpy_nor_the_add_on_on_workers(tmp_path):
    """The client of a split render (render_batch.py, the chunks) loads without bpy (a Blender
    binary may do the rendering), and Dask sends the tasks as code: a worker without the add-on
    on its path runs them."""
    no_bpy = ("import runpy, sys; sys.modules['bpy'] = None; sys.argv = ['render_batch.py', '--help'];"
              f" runpy.run_path({str(BATCH)!r}, run_name='__main__')")
    done = subprocess.run([sys.executable, "-c", no_bpy], capture_output=True, text=True,
                          timeout=120, env=subprocess_env(), cwd=ROOT)
    assert done.returncode == 0 and "--scheduler" in done.stdout, done.stderr[-2000:]
    assert "bpy" not in done.stderr
    pytest.importorskip("cloudpickle")
    from blender_addon.render import tasks

    shipped = pickle.dumps(tasks.shipped(tasks.render_command))  # as Dask pickles a graph
    worker = ("import pickle, sys; sys.modules['blender_addon'] = None;"
              " print(pickle.loads(sys.stdin.buffer.read())('/bin/blender')[:4])")
    done = subprocess.run([sys.executable, "-c", worker], input=shipped, capture_output=True,
                          timeout=120, env=subprocess_env(), cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:].decode()
    assert done.stdout.decode().strip() == "['/bin/blender', '-b', '--python-exit-code', '1']"
