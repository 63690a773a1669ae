"""The plots' thinning of long series: the thinned line covers what the dense one covers."""

from __future__ import annotations

import numpy as np
import pytest

from qnav_core.mission.plots import envelope


@pytest.mark.parametrize("n", [10, 6001, 90_001])
def test_envelope_keeps_every_bins_extremes_and_the_ends(n):
    """Against a loop over the bins: in every run of states the thinned series reaches the
    same minimum and maximum as the dense one (a spike of one state survives), the ends are
    kept, and an hour's worth of states is drawn from a few thousand."""
    rng = np.random.default_rng(n)
    series = np.cumsum(rng.normal(size=(n, 2)), axis=0)
    series[n // 3, 1] += 1e3  # one state's spike
    series[: n // 10] = 0.0  # a hover: constant runs
    keep = envelope(series, bins=1000)
    assert keep[0] == 0 and keep[-1] == n - 1 and np.all(np.diff(keep) > 0)
    if n <= 4000:
        assert np.array_equal(keep, np.arange(n))
        return
    assert len(keep) <= 2 + 4 * 1000
    width = -(-n // 1000)
    for start in range(0, n, width):
        run = np.arange(start, min(start + width, n))
        kept = keep[(keep >= run[0]) & (keep <= run[-1])]
        assert np.array_equal(series[kept].min(axis=0), series[run].min(axis=0))
        assert np.array_equal(series[kept].max(axis=0), series[run].max(axis=0))


@pytest.fixture(scope="module")
def window_mission():
    from qnav_core.base.resources import maps_dir
    from qnav_core.mission.run import MissionOptions, run_mission

    return run_mission(maps_dir() / "window.txt", MissionOptions.of(seed=0, time_budget=None,
                                                                iterations=400))


def test_every_plot_label_lies_inside_its_figure(window_mission, monkeypatch, tmp_path):
    """Drawn by Agg, everything a figure shows (axis labels, tick labels, titles, legends, as
    matplotlib's own tight box measures it) lies inside the saved figure: nothing is cut at
    the edge (the fixed margins cut the tracking error's x label)."""
    import matplotlib

    matplotlib.use("Agg")
    from qnav_core.mission import plots

    cut, seen = {}, []

    def check_then_save(fig, out, name):
        fig.canvas.draw()
        drawn = fig.get_tightbbox(fig.canvas.get_renderer())  # inches
        width, height = fig.get_size_inches()
        tolerance = 1.0 / fig.dpi  # a pixel
        if drawn.x0 < -tolerance or drawn.y0 < -tolerance or drawn.x1 > width + tolerance \
                or drawn.y1 > height + tolerance:
            cut[name] = (tuple(np.round(drawn.extents, 3)), (width, height))
        seen.append(name)
        matplotlib.pyplot.close(fig)
        return tmp_path / name

    monkeypatch.setattr(plots, "_save", check_then_save)
    plots.plot_mission(window_mission, out=None)
    assert sorted(seen) == sorted(plots.PLOTS)
    assert not cut, cut


def test_a_room_without_blocks_and_a_straight_plan_is_plotted(tmp_path):
    """No blocks and no tree (the straight line from start to goal is the plan): mplot3d cannot
    add an empty collection, and ``qnav fly`` on an empty room ended in a traceback."""
    import matplotlib

    matplotlib.use("Agg")
    from qnav_core.base.outputs import OutputFolder
    from qnav_core.mission import plots
    from qnav_core.mission.run import MissionOptions, run_mission
    from qnav_core.world.maps import parse_text

    room = parse_text("boundary 0 0 0 5 5 2.5\n", "room.txt")
    m = run_mission(room, MissionOptions.of(seed=0, time_budget=None, iterations=200),
                    start=(1, 1, 1), goal=(4, 4, 1))
    assert len(m.map.blocks) == 0 and not (m.plan.tree_parents >= 0).any()
    with OutputFolder(tmp_path / "out", plots.PLOTS) as folder:
        written = plots.plot_mission(m, folder)
        folder.finish()
    assert sorted(p.name for p in written) == sorted(plots.PLOTS)
    assert all((tmp_path / "out" / name).stat().st_size > 1000 for name in plots.PLOTS)
