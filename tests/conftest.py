"""Shared test setup: helpers importable from every test, and repeatable property tests."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import settings

sys.path.insert(0, str(Path(__file__).resolve().parent))

# Every random thing is seeded: hypothesis draws the same examples on every run.
settings.register_profile("qnav", derandomize=True, database=None)
settings.load_profile("qnav")


@pytest.fixture
def full_disk(tmp_path):
    """A real full disk: a 1 MiB tmpfs (root in a sandbox can mount one, as CI's machine does;
    skipped with the reason elsewhere, but never under CI, which must run it)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        reason = f"cannot mount a tmpfs here: {done.stderr.strip()}"
        if os.environ.get("CI"):
            pytest.fail(f"{reason}; CI must run the full-disk tests")
        pytest.skip(reason)
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=True)


def _signal_state() -> tuple:
    import signal

    mask = sorted(signal.pthread_sigmask(signal.SIG_BLOCK, [])) if hasattr(
        signal, "pthread_sigmask") else []
    return signal.getsignal(signal.SIGINT), tuple(mask)


@pytest.fixture(autouse=True)
def _signals_left_as_found(request):
    """Every test leaves this process's Ctrl-C as it found it: a SIGINT ignored or blocked here
    is inherited by every later test's subprocess, whose Ctrl-C then never arrives."""
    before = _signal_state()
    yield
    after = _signal_state()
    if after != before:
        import signal

        signal.signal(signal.SIGINT, before[0])
        if hasattr(signal, "pthread_sigmask"):
            signal.pthread_sigmask(signal.SIG_SETMASK, list(before[1]))
        with open(os.environ.get("QNAV_SIGNAL_LOG", os.devnull), "a") as log:
            log.write(f"{request.node.nodeid}: {before} -> {after}\n")
        pytest.fail(f"the test changed this process's SIGINT handling: {before} -> {after}")


ONCE = {
    "tests/blender/test_window_tour.py": "Debian's Blender binary in a window",
    "tests/blender/test_addon_window.py": "Debian's Blender binary in a window",
    "tests/blender/test_editor_window.py": "Debian's Blender binary in a window",
    "tests/blender/test_drag_window.py": "Debian's Blender binary in a window",
    "tests/blender/test_overlay_window.py": "Debian's Blender binary in a window",
    "tests/blender/test_render.py::test_short_render_writes_stills_and_a_playable_video[blender]":
        "Debian's Blender binary",
    "tests/blender/test_render.py::test_bad_input_is_one_line_and_exit_2[blender-":
        "Debian's Blender binary",
    "tests/blender/test_video_overlay.py::test_the_default_video_has_a_title_a_hud_and_the_drone_moving[blender]":
        "Debian's Blender binary",
    "tests/blender/test_stills.py": "a still's resolution and alpha (the stills' code runs in both:"
                                    " test_render)",
    "tests/core/test_viewer_browser.py": "Debian's chromium (the page's figure is tested in both:"
                                         " test_viewer)",
    "tests/blender/test_extension.py::test_lean_zip_leaves_the_compiler_out":
        "the zip builder's wheel choice, the same for any interpreter (the full zip is built,"
        " installed and flown in every environment)",
    "tests/blender/test_render.py::test_batch_continues_past_a_failing_mission":
        "render_batch's bookkeeping of its subprocesses (single renders run in both)",
    "tests/core/test_cli_properties.py": "the CLI's argument handling, 60 subprocesses",
    "tests/core/test_cluster.py": "a Dask cluster's protocol and its workers' deaths",
    "tests/core/test_team_export.py::test_bench_team_rows_on_a_dask_cluster":
        "a team's row through the Dask executor (the same row on the local bench runs in both)",
    "tests/blender/test_cluster_renders.py": "a Dask cluster's protocol (the renders run in both)",
    "tests/core/test_kernel.py::test_a_cold_cache_compiles_in_the_background_once":
        "numba's cold cache, compiled in the background (the compiled kernel's twin tests run"
        " in both)",
    "tests/core/test_executor.py::test_missions_in_warm_workers_fly_as_in_one_process":
        "the bench's missions in warm workers (the executor's own tests run in both)",
    "tests/core/test_bench.py": "the bench's rows, resume and interrupts: files and processes"
                                " (its missions are test_mission's, run in both)",
    "tests/core/test_outputs.py": "the output folder's locks, manifests and full disks: the"
                                  " file system, not numpy or bpy",
    "tests/core/test_packaging.py": "the wheel's contents and an install outside the checkout"
                                    " (the extension zip is built and flown in every"
                                    " environment)",
    "tests/blender/test_incremental_video.py::test_the_video_rendered_where_it_changes_is_the_"
    "whole_frames_video[workbench-top]":
        "a second camera and engine of the same comparison (workbench-oblique runs in every"
        " environment; the window tests run both cameras in both)",
    "tests/blender/test_incremental_video.py::test_the_video_rendered_where_it_changes_is_the_"
    "whole_frames_video[cycles-oblique]":
        "a second camera and engine of the same comparison (workbench-oblique runs in every"
        " environment; test_render's Cycles chase renders in both)",
    "tests/core/test_team_targets.py::test_a_target_team_flies_with_every_pair_apart[head_on]":
        "a second team target (the floor grid's runs in every environment, and test_team's"
        " swap)",
    "tests/core/test_real_maps.py::test_every_real_map_flies_or_is_correctly_impossible[ece276b_maze":
        "the course's two slowest maps (the other real maps fly in every environment)",
    "tests/core/test_real_maps.py::test_every_real_map_flies_or_is_correctly_impossible[ece276b_monza":
        "the course's two slowest maps (the other real maps fly in every environment)",
}
"""Tests marked ``once``: what they test does not depend on the venv's Python, numpy or bpy
(a Blender binary with its own Python, a protocol, argument handling), so ``.ci/run``'s second
and third environments leave them out (``-m "not once"``) and the README's command runs them.
Keys are node-id prefixes; values say why."""


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "once: run in one environment only (see conftest.ONCE)")


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if any(item.nodeid.startswith(prefix) for prefix in ONCE):
            item.add_marker(pytest.mark.once)
