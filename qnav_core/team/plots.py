"""A team's plots (the ``plot`` extra's matplotlib), written into the team's folder: the map and
every drone's flight from the top and obliquely, one colour per drone, and the separation over
time (each drone's normalised ellipsoid distance to its nearest teammate, on the flown states)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..base.outputs import OutputFolder
from ..mission.plots import LAYOUT, _block_faces, _save, envelope, oblique_axes
from .colours import drone_rgb
from .run import TeamMission
from .separation import Separation

TEAM_PLOTS = ("team_top.png", "team_oblique.png", "separation.png")
"""The team plots' file names, as ``plot_team`` writes them."""


def drone_colours(n: int) -> np.ndarray:
    """(n, 3) sRGB in 0-1, one per drone in the team file's order: the team's palette
    (``colours.py``), so that a drone has the same colour here as in Blender and its renders."""
    return np.array([drone_rgb(k) for k in range(n)]).reshape(n, 3)


def write_team_plots(outcome: TeamMission, out: OutputFolder) -> str:
    """Write the plots if matplotlib is there; the note saying which."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return "plots skipped: matplotlib is not installed (pip install 'qnav[plot]')"
    return f"wrote {len(plot_team(outcome, out))} team plots"


def plot_team(outcome: TeamMission, out: OutputFolder) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    colours = drone_colours(len(outcome.missions))
    return [_top(outcome, colours, out), _oblique(outcome, colours, out),
            _separation(outcome, colours, out)]


def _title(outcome: TeamMission, view: str) -> str:
    return f"{Path(outcome.map.source).name}: {len(outcome.missions)} drones, {view}"


def _top(outcome: TeamMission, colours: np.ndarray, out: OutputFolder) -> Path:
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    m = outcome.map
    fig, ax = plt.subplots(figsize=(8, 8), layout=LAYOUT)
    if len(m.blocks):
        order = np.argsort(m.blocks[:, 5], kind="stable")
        lo, hi = m.blocks[order, :2], m.blocks[order, 3:5]
        feet = np.stack([lo, np.c_[hi[:, 0], lo[:, 1]], hi, np.c_[lo[:, 0], hi[:, 1]]], axis=1)
        ax.add_collection(PolyCollection(feet, facecolors=(0.55, 0.55, 0.55, 0.45),
                                         edgecolors=(0.2, 0.2, 0.2, 0.6), linewidths=0.4))
    for colour, (name, mission) in zip(colours, outcome.missions.items()):
        pos = mission.flight.pos
        ax.plot(*pos[envelope(pos), :2].T, color=colour, lw=1.2, label=name)
        ax.scatter(*pos[0, :2], color=colour, marker="o", s=25, zorder=3)
        ax.scatter(*mission.report.goal[:2], color=colour, marker="x", s=35, zorder=3)
    ax.set_xlim(m.boundary[0], m.boundary[3])
    ax.set_ylim(m.boundary[1], m.boundary[4])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    _legend(ax, len(colours))
    ax.set_title(_title(outcome, "top view (o start, x goal)"))
    return _save(fig, out, "team_top.png")


def _oblique(outcome: TeamMission, colours: np.ndarray, out: OutputFolder) -> Path:
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    m = outcome.map
    fig = plt.figure(figsize=(8, 8), layout=LAYOUT)
    ax = fig.add_subplot(111, projection="3d")
    if len(m.blocks):
        ax.add_collection3d(Poly3DCollection(_block_faces(m.blocks),
                                             facecolors=(0.55, 0.55, 0.55, 0.2),
                                             edgecolor=(0.3, 0.3, 0.3, 0.3), lw=0.3))
    for colour, (name, mission) in zip(colours, outcome.missions.items()):
        pos = mission.flight.pos
        ax.plot(*pos[envelope(pos)].T, color=colour, lw=1.2, label=name)
    oblique_axes(ax, m.boundary)
    _legend(ax, len(colours))
    ax.set_title(_title(outcome, "oblique view"))
    return _save(fig, out, "team_oblique.png")


def nearest_teammate(t: np.ndarray, pos: np.ndarray, separation: Separation) -> np.ndarray:
    """(N, K): each drone's normalised ellipsoid distance to its nearest teammate at each time
    of the common clock (``pos`` (N, K, 3)); inf for a drone alone."""
    n, k, _ = pos.shape
    nearest = np.full((n, k), np.inf)
    for i in range(k):
        for j in range(i + 1, k):
            d = separation.distance(pos[:, i], pos[:, j])
            nearest[:, i] = np.minimum(nearest[:, i], d)
            nearest[:, j] = np.minimum(nearest[:, j], d)
    return nearest


def _separation(outcome: TeamMission, colours: np.ndarray, out: OutputFolder) -> Path:
    import matplotlib.pyplot as plt

    r = outcome.report
    fig, ax = plt.subplots(figsize=(9, 4.5), layout=LAYOUT)
    if len(outcome.missions) > 1:
        nearest = nearest_teammate(outcome.t, outcome.pos, outcome.plan.separation)
        for colour, name, column in zip(colours, outcome.missions, nearest.T):
            keep = envelope(column[:, None])
            ax.plot(outcome.t[keep], column[keep], color=colour, lw=1.0, label=name)
        ax.set_yscale("log")
    ax.axhline(1.0, color="r", lw=1.2, label="ellipsoid (d = 1)")
    ax.axhline(outcome.plan.factor, color="r", lw=0.8, ls="--",
               label=f"planned at d >= {outcome.plan.factor:g}")
    if r.closest_pair:
        pair = r.closest_pair
        ax.plot(pair["t_s"], pair["d"], "ko", ms=5)
        ax.annotate(f"{pair['drones'][0]}-{pair['drones'][1]} d = {pair['d']:.2f}",
                    (pair["t_s"], pair["d"]), textcoords="offset points", xytext=(6, 6))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("distance to the nearest teammate (normalised)")
    ax.grid(alpha=0.3, which="both")
    _legend(ax, len(colours) + 2)
    sep = r.separation or {}
    ax.set_title(f"separation, flown at 500 Hz: rx = {sep.get('rx_m', 0):g} m,"
                 f" rz = {sep.get('rz_m', 0):g} m")
    return _save(fig, out, "separation.png")


def _legend(ax, entries: int) -> None:
    """The legend, in columns when the team is large (a legend of 32 rows hides the map)."""
    ax.legend(loc="upper left", fontsize="small" if entries > 10 else None,
              ncols=max(1, -(-entries // 12)))

