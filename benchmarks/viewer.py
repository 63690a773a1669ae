"""The mission's browser page (``qnav view``, ``qnav_core/scene/viewer.py``) on the window, the
forest and the city: the page's size, the time to write it, Chromium's time to load and draw it,
and the time of one slider step.

    .venv/bin/python benchmarks/viewer.py [--maps window forest city] [--iterations 3000]
                                          [--folders DIR ...] [--steps 5]

Each map is flown once (seed 0, a fixed iteration budget), or ``--folders`` names folders of
``qnav fly`` to read instead. The page is loaded in Debian's chromium, headless, driven by
playwright (``executable_path``; WebGL is SwiftShader's, on the CPU). ``load`` runs from the
navigation until the plot holds its data and its WebGL canvas and two animation frames have
passed (a picture drawn); ``plotly.js`` is the same for a page with one 3-D point, what any
plotly 3-D page costs on this machine before a mission's data. ``step`` is one
``Plotly.animate`` to a frame (the slider's action), the mean of ``--steps``. The ``cpu``
columns are the CPU seconds of the browser's processes (renderer, GPU, browser) over the same
span: on a busy machine they say more than the wall time.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from qnav_core.base.resources import maps_dir
from qnav_core.mission.arrays import MissionArrays
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.scene.viewer import DIV_ID, mission_figure, mission_html

READY = """() => { const gd = document.getElementById('DIV'); return Boolean(gd && gd._fullData
    && gd._fullData.length && gd.querySelector('canvas')); }""".replace("DIV", DIV_ID)
TWO_FRAMES = "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
STEP = """async (name) => { const t = performance.now();
    await Plotly.animate('DIV', [name], {mode: 'immediate', frame: {duration: 0, redraw: true},
                                        transition: {duration: 0}});
    await new Promise(r => requestAnimationFrame(r));
    return performance.now() - t; }""".replace("DIV", DIV_ID)
TICK = os.sysconf("SC_CLK_TCK")


def browser_cpu_s() -> float:
    """CPU seconds of this process's descendants that are Chromium (its browser, renderer and
    GPU processes; not other users' browsers)."""
    parents, cpu = {}, {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            parents[int(entry)] = int(fields[1])
            if os.readlink(f"/proc/{entry}/exe").startswith("/usr/lib/chromium/"):
                cpu[int(entry)] = (int(fields[11]) + int(fields[12])) / TICK
        except OSError:
            continue

    def mine(pid: int) -> bool:
        while pid > 1:
            pid = parents.get(pid, 0)
            if pid == os.getpid():
                return True
        return False

    return sum(seconds for pid, seconds in cpu.items() if mine(pid))


def missions(args: argparse.Namespace) -> list[tuple[str, dict]]:
    """(name, arrays) per map flown, or per folder given."""
    if args.folders:
        return [(Path(f).name, MissionArrays.load(Path(f) / "mission.npz").to_dict())
                for f in args.folders]
    out = []
    for name in args.maps:
        mission = run_mission(maps_dir() / f"{name}.txt",
                              MissionOptions.of(iterations=args.iterations, time_budget=None))
        if mission.flight is None:
            print(f"{name}: mission {mission.status}, not shown")
            continue
        out.append((name, mission.arrays()))
    return out


def load(page, path: Path) -> tuple[float, float]:
    """Wall and CPU seconds from navigation to a drawn plot."""
    cpu, start = browser_cpu_s(), time.perf_counter()
    page.goto(path.as_uri(), timeout=600_000)
    page.wait_for_function(READY, timeout=600_000, polling=20)
    page.evaluate(TWO_FRAMES)
    return time.perf_counter() - start, browser_cpu_s() - cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["window", "forest", "city"])
    parser.add_argument("--folders", nargs="+", help="folders of qnav fly, instead of flying --maps")
    parser.add_argument("--iterations", type=int, default=3000)
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    flown = missions(args)
    work = Path(tempfile.mkdtemp(prefix="qnav-viewer-"))
    rows = []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=args.chromium, headless=True)
        baseline = work / "plotly.html"
        baseline.write_text(mission_html({"boundary": [0, 0, 0, 1, 1, 1], "blocks": [],
                                          "colors": [], "margin": float("nan")}))
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        base_s, base_cpu = load(page, baseline)
        page.close()
        for name, arrays in flown:
            start = time.perf_counter()
            html = mission_html(arrays, f"{name}: benchmark")
            (work / f"{name}.html").write_text(html)
            write_s = time.perf_counter() - start
            figure = mission_figure(arrays)
            frames = len(figure["frames"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            errors = []
            page.on("console", lambda m, e=errors: e.append(m.text) if m.type == "error" else None)
            load_s, load_cpu = load(page, work / f"{name}.html")
            picks = [str(round(frames * (k + 1) / (args.steps + 1))) for k in range(args.steps)]
            cpu = browser_cpu_s()
            steps = [page.evaluate(STEP, pick) for pick in picks]
            step_cpu = (browser_cpu_s() - cpu) / len(picks)
            page.close()
            blocks = len(arrays["blocks"])
            rows.append((name, blocks, len(arrays["t_des"]), frames, len(html.encode()) / 1e6,
                         write_s, load_s, load_cpu, sum(steps) / len(steps) / 1e3, step_cpu,
                         len(errors)))
        browser.close()
    print(f"plotly.js alone (a page with one 3-D trace): load {base_s:.2f} s, cpu {base_cpu:.2f} s\n")
    print(f"{'map':<8} {'blocks':>6} {'traj pts':>8} {'frames':>6} {'MB':>5} {'write s':>7}"
          f" {'load s':>6} {'cpu s':>6} {'step s':>6} {'cpu s':>6} {'errors':>6}")
    print("-" * 80)
    for r in rows:
        print(f"{r[0]:<8} {r[1]:>6,} {r[2]:>8,} {r[3]:>6} {r[4]:>5.2f} {r[5]:>7.2f} {r[6]:>6.2f}"
              f" {r[7]:>6.2f} {r[8]:>6.3f} {r[9]:>6.3f} {r[10]:>6}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
