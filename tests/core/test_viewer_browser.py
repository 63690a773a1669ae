"""The mission's page in a real browser: Debian's chromium, headless, driven by playwright (its
own browser download is not used). The page loads with no console error, holds the expected
traces (as many boxes as the map has blocks, the path's waypoints), the slider moves the drone,
and its picture is not blank. Skipped without chromium or playwright, except under CI, which
installs both (.ci/run, the test extra). The screenshot is kept in ``QNAV_ARTIFACTS`` (CI sets
it) for a person to look at."""

from __future__ import annotations

import io
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from tools import needs_browser, needs_module

from qnav_core.base.resources import maps_dir
from qnav_core.mission.run import MissionOptions, run_mission

LOAD_TIMEOUT_MS = 180_000
"""Generous: plotly.js alone takes seconds to start on a loaded 2-core machine's software GL."""
READY = """() => { const gd = document.querySelector('.js-plotly-plot');
    return Boolean(gd && gd._fullData && gd._fullData.length && gd.querySelector('canvas')); }"""
FULL_DATA = """() => document.querySelector('.js-plotly-plot')._fullData.map(
    d => ({meta: d.meta, type: d.type, visible: d.visible, n: d.x.length,
           first: [d.x[0], d.y[0], d.z[0]]}))"""
DRONE = """() => { const d = document.querySelector('.js-plotly-plot')._fullData.find(
    t => t.meta === 'drone'); return [d.x[0], d.y[0], d.z[0], d.customdata[0][0]]; }"""


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """The window mission's page, open in headless chromium; console errors collected."""
    chromium = needs_browser()
    sync_api = needs_module("playwright.sync_api")
    viewer = needs_module("qnav_core.scene.viewer")
    needs_module("plotly")
    mission = run_mission(maps_dir() / "window.txt", MissionOptions.of(iterations=300, time_budget=None))
    assert mission.status == "success"
    arrays = mission.arrays()
    page_file = tmp_path_factory.mktemp("page") / "mission.html"
    page_file.write_text(viewer.mission_html(arrays, "window.txt: success"))
    errors: list[str] = []
    with sync_api.sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=chromium, headless=True)
        try:
            page = launched.new_page(viewport={"width": 960, "height": 640})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda err: errors.append(f"page error: {err}"))
            page.goto(page_file.as_uri(), timeout=LOAD_TIMEOUT_MS)
            page.wait_for_function(READY, timeout=LOAD_TIMEOUT_MS, polling=100)
            page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
            yield SimpleNamespace(page=page, errors=errors, arrays=arrays)
        finally:
            launched.close()


def test_the_page_loads_without_console_errors(browser):
    assert browser.errors == []


def test_the_scene_holds_the_expected_traces(browser):
    blocks = sum(line.split()[:1] == ["block"] for line in
                 (maps_dir() / "window.txt").read_text().splitlines())
    traces = {t["meta"]: t for t in browser.page.evaluate(FULL_DATA)}
    assert list(traces) == ["blocks", "shells", "boundary", "tree", "path", "trajectory", "ends",
                            "trail", "drone"]
    assert traces["blocks"]["type"] == "mesh3d" and traces["blocks"]["n"] == 8 * blocks
    assert traces["shells"]["visible"] == "legendonly"
    waypoints = browser.arrays["waypoints"]
    assert traces["path"]["n"] == len(waypoints)
    np.testing.assert_allclose(traces["path"]["first"], waypoints[0])
    assert traces["trajectory"]["n"] > 10 and traces["drone"]["n"] == 1
    frames = browser.page.evaluate("() => document.querySelector('.js-plotly-plot')"
                                   "._transitionData._frames.length")
    assert 2 <= frames <= 200


def test_the_slider_moves_the_drone(browser):
    page = browser.page
    before = page.evaluate(DRONE)
    last = page.evaluate("() => document.querySelector('.js-plotly-plot')._transitionData"
                         "._frames.length - 1")
    page.evaluate(f"""() => Plotly.animate(document.querySelector('.js-plotly-plot'), ['{last}'],
        {{mode: 'immediate', frame: {{duration: 0, redraw: true}}, transition: {{duration: 0}}}})""")
    after = page.evaluate(DRONE)
    assert after != before
    np.testing.assert_allclose(after[:3], browser.arrays["pos"][-1], atol=1e-6)
    assert after[3] == pytest.approx(browser.arrays["t"][-1])
    active = page.evaluate("() => document.querySelector('.js-plotly-plot')._fullLayout.sliders[0].active")
    assert active == last


def test_the_picture_is_not_blank(browser):
    image = needs_module("PIL.Image")
    png = browser.page.screenshot()
    kept = Path(os.environ["QNAV_ARTIFACTS"]) / "viewer" if os.environ.get("QNAV_ARTIFACTS") else None
    if kept is not None:
        kept.mkdir(parents=True, exist_ok=True)
        (kept / "window_mission_html.png").write_bytes(png)
    pixels = np.asarray(image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    scene = pixels[100:-100, 150:-150]  # the 3-D view, without the title, legend and slider
    assert scene.std() > 15
    colours = np.unique(scene.reshape(-1, 3).astype(np.uint8), axis=0)
    assert len(colours) > 50  # shaded blocks, lines and the speed's colours, not a flat fill
