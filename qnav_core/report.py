"""A mission's files: ``report.json`` (the contract), ``mission.npz`` (what Blender draws), plots.

Plots need matplotlib (the ``plot`` extra); without it the mission's files are still written and
``write_outputs`` says the plots were skipped.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .mission import Mission

REPORT = "report.json"
ARRAYS = "mission.npz"


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def prepare_directory(out: Path, force: bool) -> None:
    """Create ``out``; refuse a non-empty existing one unless ``force`` (then only qnav's own
    files in it are replaced: nothing else is deleted)."""
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} exists and is not a directory")
    if out.exists() and any(out.iterdir()) and not force:
        raise FileExistsError(f"{out} exists and is not empty; pass --force to write into it")
    out.mkdir(parents=True, exist_ok=True)


def read_arrays(path: str | Path, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """The arrays of a ``mission.npz``; ValueError, one line naming the file, if it is missing,
    not an npz, or lacks one of ``required``."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: not a mission.npz ({err})") from None
    missing = [key for key in required if key not in arrays]
    if missing:
        raise ValueError(f"{path}: not a mission.npz of qnav fly (no {', '.join(missing)})")
    return arrays


def write_outputs(mission: Mission, out: Path, plots: bool = True) -> list[str]:
    """Write the report, the arrays and (if matplotlib is there) the plots; returns notes."""
    notes = []
    (out / REPORT).write_text(json.dumps(_jsonable(mission.report), indent=1) + "\n")
    arrays = mission.arrays()
    if arrays:
        np.savez_compressed(out / ARRAYS, **arrays)
    if plots and mission.flight is not None:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            notes.append("plots skipped: matplotlib is not installed (pip install 'qnav[plot]')")
        else:
            written = plot_mission(mission, out)
            notes.append(f"wrote {len(written)} plots")
    return notes


def plot_mission(mission: Mission, out: Path) -> list[Path]:
    """Tracking plots over time and top/oblique views of the map, tree, path and flight."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    written = []
    f, traj = mission.flight, mission.trajectory
    des = traj.evaluate(f.t)
    for name, actual, wanted, unit in (("position", f.pos, des.pos, "m"),
                                       ("velocity", f.vel, des.vel, "m/s")):
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for i, ax in enumerate(axes):
            ax.plot(f.t, wanted[:, i], "k--", lw=1, label="desired")
            ax.plot(f.t, actual[:, i], "C0", lw=1.2, label="flown")
            ax.set_ylabel(f"{'xyz'[i]} ({unit})")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right")
        axes[-1].set_xlabel("time (s)")
        fig.suptitle(f"{name}: desired and flown")
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    fig, ax = plt.subplots(figsize=(9, 3.5))
    ax.plot(f.t, f.tracking_error * 100, "C3")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tracking error (cm)")
    ax.grid(alpha=0.3)
    path = out / "tracking_error.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)

    m, p = mission.map, mission.plan
    segments = p.tree_parents >= 0
    tree_a = p.tree_nodes[p.tree_parents[segments]]
    tree_b = p.tree_nodes[segments]
    samples = traj.sample(50).pos
    for view in ("top", "oblique"):
        fig = plt.figure(figsize=(8, 8))
        ax = fig.add_subplot(111, projection="3d")
        faces = []
        for box in m.blocks:
            lo, hi = box[:3], box[3:]
            c = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]],
                          [lo[0], hi[1], lo[2]], [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]],
                          [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
            for q in ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5),
                      (0, 3, 7, 4)):
                faces.append(c[list(q)])
        ax.add_collection3d(Poly3DCollection(faces, facecolor=(0.6, 0.6, 0.6, 0.25),
                                             edgecolor=(0.3, 0.3, 0.3, 0.3), lw=0.3))
        ax.add_collection3d(Line3DCollection(np.stack([tree_a, tree_b], axis=1),
                                             colors=[(0.2, 0.4, 1.0, 0.15)], linewidths=0.4))
        ax.plot(*p.waypoints.T, "r-", lw=1.5, label="path")
        ax.scatter(*p.waypoints.T, color="g", s=12, label="waypoints")
        ax.plot(*samples.T, color="C0", lw=1.2, label="trajectory")
        ax.plot(*f.pos.T, color="k", lw=0.8, ls="--", label="flown")
        ax.set_xlim(m.boundary[0], m.boundary[3])
        ax.set_ylim(m.boundary[1], m.boundary[4])
        ax.set_zlim(m.boundary[2], m.boundary[5])
        ax.set_box_aspect(m.boundary[3:] - m.boundary[:3])
        if view == "top":
            ax.view_init(elev=90, azim=-90)
        else:
            ax.view_init(elev=30, azim=-60)
        ax.legend(loc="upper left")
        ax.set_title(f"{Path(m.source).name}: {view} view")
        path = out / f"map_{view}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
