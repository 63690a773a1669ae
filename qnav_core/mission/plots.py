"""A mission's plots (the ``plot`` extra's matplotlib): tracking over time, and the map, tree,
path and flight from the top and obliquely; written into the mission's folder by
``folder.write_outputs``, each atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..base.outputs import OutputFolder
from .run import Mission

LAYOUT = "constrained"
"""Every figure's layout engine: matplotlib places the axes so that every label, title and
legend fits inside the figure (the default fixed margins cut the tracking error's x label)."""
OBLIQUE_ZOOM = 0.88
"""The oblique view's box drawn at this size within its axes: a 3-D axes' labels stick out of
the box the layout engine measures, and at full size the z label was cut at the right edge."""
DPI = 110
"""The plots' resolution: 990x770 px for the 9x7 in time series."""

PLOTS = ("position.png", "velocity.png", "tracking_error.png", "map_top.png", "map_oblique.png")
"""The plots' file names, as ``plot_mission`` writes them."""


def write_plots(mission: Mission, out: OutputFolder) -> str:
    """Write the plots if matplotlib is there; the note saying which (so that a missing extra
    skips the plots, never the mission's files)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return "plots skipped: matplotlib is not installed (pip install 'qnav[plot]')"
    return f"wrote {len(plot_mission(mission, out))} plots"


def plot_mission(mission: Mission, out: OutputFolder) -> list[Path]:
    """Tracking plots over time and top/oblique views of the map, tree, path and flight."""
    import matplotlib

    matplotlib.use("Agg")  # before the helpers import pyplot: files only, no display
    return _plot_time_series(mission, out) + _plot_map_views(mission, out)


def _plot_time_series(mission: Mission, out: OutputFolder) -> list[Path]:
    """The plots over time: position and velocity, desired and flown, and the tracking error."""
    import matplotlib.pyplot as plt

    written = []
    f, traj = mission.flight, mission.trajectory
    des = traj.evaluate(f.t)
    for name, actual, wanted, unit in (("position", f.pos, des.pos, "m"),
                                       ("velocity", f.vel, des.vel, "m/s")):
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True, layout=LAYOUT)
        for i, ax in enumerate(axes):
            keep = envelope(np.column_stack([wanted[:, i], actual[:, i]]))
            ax.plot(f.t[keep], wanted[keep, i], "k--", lw=1, label="desired")
            ax.plot(f.t[keep], actual[keep, i], "C0", lw=1.2, label="flown")
            ax.set_ylabel(f"{'xyz'[i]} ({unit})")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right")
        axes[-1].set_xlabel("time (s)")
        fig.suptitle(f"{name}: desired and flown")
        written.append(_save(fig, out, f"{name}.png"))
    fig, ax = plt.subplots(figsize=(9, 3.5), layout=LAYOUT)
    keep = envelope(f.tracking_error[:, None])
    ax.plot(f.t[keep], f.tracking_error[keep] * 100, "C3")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tracking error (cm)")
    ax.grid(alpha=0.3)
    written.append(_save(fig, out, "tracking_error.png"))
    return written


def _plot_map_views(mission: Mission, out: OutputFolder) -> list[Path]:
    """The map from the top (2-D: blocks as their footprints, tallest on top) and obliquely (3-D):
    blocks, tree, path, trajectory and flight."""
    return [_plot_top_view(mission, out), _plot_oblique_view(mission, out)]


def _plot_top_view(mission: Mission, out: OutputFolder) -> Path:
    """From above, in plain 2-D axes (a 3-D axes seen from the top draws the same picture at
    several times the cost): each block's footprint in its map colour, the tree as one
    LineCollection, then path, waypoints, trajectory and flight."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PolyCollection

    m, p, f = mission.map, mission.plan, mission.flight
    fig, ax = plt.subplots(figsize=(8, 8), layout=LAYOUT)
    order = np.argsort(m.blocks[:, 5], kind="stable")  # higher blocks drawn over lower ones
    lo, hi = m.blocks[order, :2], m.blocks[order, 3:5]
    footprints = np.stack([lo, np.c_[hi[:, 0], lo[:, 1]], hi, np.c_[lo[:, 0], hi[:, 1]]], axis=1)
    colours = np.clip(np.asarray(m.colors, dtype=float)[order] / 255.0, 0.0, 1.0)  # 0-255 in maps
    ax.add_collection(PolyCollection(footprints, facecolors=np.c_[colours, np.full(len(order), 0.55)],
                                     edgecolors=(0.2, 0.2, 0.2, 0.6), linewidths=0.4))
    segments = p.tree_parents >= 0
    tree = np.stack([p.tree_nodes[p.tree_parents[segments]], p.tree_nodes[segments]], axis=1)
    ax.add_collection(LineCollection(tree[:, :, :2], colors=[(0.2, 0.4, 1.0, 0.15)],
                                     linewidths=0.4))
    samples = mission.trajectory.sample(50).pos
    ax.plot(*p.waypoints[:, :2].T, "r-", lw=1.5, label="path")
    ax.scatter(*p.waypoints[:, :2].T, color="g", s=12, zorder=3, label="waypoints")
    ax.plot(*samples[:, :2].T, color="C0", lw=1.2, label="trajectory")
    ax.plot(*f.pos[envelope(f.pos), :2].T, color="k", lw=0.8, ls="--", label="flown")
    ax.set_xlim(m.boundary[0], m.boundary[3])
    ax.set_ylim(m.boundary[1], m.boundary[4])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper left")
    ax.set_title(f"{Path(m.source).name}: top view")
    return _save(fig, out, "map_top.png")


def _plot_oblique_view(mission: Mission, out: OutputFolder) -> Path:
    """The 3-D view from above a corner."""
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    m, p, f = mission.map, mission.plan, mission.flight
    segments = p.tree_parents >= 0
    tree_a = p.tree_nodes[p.tree_parents[segments]]
    tree_b = p.tree_nodes[segments]
    samples = mission.trajectory.sample(50).pos
    fig = plt.figure(figsize=(8, 8), layout=LAYOUT)
    ax = fig.add_subplot(111, projection="3d")
    colours = np.clip(np.asarray(m.colors, dtype=float) / 255.0, 0.0, 1.0)  # 0-255 in maps
    faces = np.c_[np.repeat(colours, 6, axis=0), np.full(6 * len(colours), 0.3)]
    if len(m.blocks):  # mplot3d cannot add an empty collection (a room without blocks)
        ax.add_collection3d(Poly3DCollection(_block_faces(m.blocks), facecolors=faces,
                                             edgecolor=(0.3, 0.3, 0.3, 0.3), lw=0.3))
    if len(tree_b):  # nor an empty tree (a straight line from start to goal)
        ax.add_collection3d(Line3DCollection(np.stack([tree_a, tree_b], axis=1),
                                             colors=[(0.2, 0.4, 1.0, 0.15)], linewidths=0.4))
    ax.plot(*p.waypoints.T, "r-", lw=1.5, label="path")
    ax.scatter(*p.waypoints.T, color="g", s=12, label="waypoints")
    ax.plot(*samples.T, color="C0", lw=1.2, label="trajectory")
    ax.plot(*f.pos[envelope(f.pos)].T, color="k", lw=0.8, ls="--", label="flown")
    oblique_axes(ax, m.boundary)
    ax.legend(loc="upper left")
    ax.set_title(f"{Path(m.source).name}: oblique view")
    return _save(fig, out, "map_oblique.png")


def oblique_axes(ax, boundary: np.ndarray) -> None:
    """A 3-D axes framed on the map's boundary, to scale, seen from above a corner, labelled."""
    ax.set_xlim(boundary[0], boundary[3])
    ax.set_ylim(boundary[1], boundary[4])
    ax.set_zlim(boundary[2], boundary[5])
    ax.set_box_aspect(boundary[3:] - boundary[:3], zoom=OBLIQUE_ZOOM)
    ax.view_init(elev=30, azim=-60)
    for axis, name in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), "xyz"):
        axis(f"{name} (m)")


PLOT_BINS = 1500
"""Bins a plotted series is thinned to (about the plots' width in pixels, 990 at 110 dpi)."""


def envelope(series: np.ndarray, bins: int = PLOT_BINS) -> np.ndarray:
    """Indices that draw ``series`` (N, k) as its full-resolution line would look: the first
    and last, and in each of ``bins`` equal runs the extreme states of every column, in order
    (a line through them covers every pixel the dense line covers, spikes included; an hour's
    flight is 1.8 million states at 2 ms, which Agg draws slowly for nothing)."""
    n = len(series)
    if n <= 4 * bins:
        return np.arange(n)
    width = -(-n // bins)
    start = np.arange(bins) * width
    keep = [np.array([0, n - 1])]
    for column in np.asarray(series).reshape(n, -1).T:
        runs = np.pad(column, (0, bins * width - n), mode="edge").reshape(bins, width)
        for pick in (np.argmin, np.argmax):
            keep.append(np.minimum(start + pick(runs, axis=1), n - 1))
    return np.unique(np.concatenate(keep))


def _block_faces(blocks: np.ndarray) -> list[np.ndarray]:
    """The six faces of every block, each (4, 3) corners, for a Poly3DCollection."""
    faces = []
    for box in blocks:
        lo, hi = box[:3], box[3:]
        c = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]],
                      [lo[0], hi[1], lo[2]], [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]],
                      [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
        for q in ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5),
                  (0, 3, 7, 4)):
            faces.append(c[list(q)])
    return faces


def _save(fig, out: OutputFolder, name: str) -> Path:
    """Write ``fig`` as ``name`` (atomically) and close it (a mission makes several; open figures
    add up)."""
    import matplotlib.pyplot as plt

    try:
        return out.write(name, lambda handle: fig.savefig(handle, dpi=DPI, format="png"))
    finally:
        plt.close(fig)
