"""A mission in the browser: one self-contained HTML page (plotly, the ``view`` extra) showing
the blocks, the inflated shells, the tree, the path, the trajectory coloured by speed and the
drone flying along its flown states, with a time slider and a play button.

``mission_figure`` builds the page's figure as a plain dict (numpy only, so its structure is
tested without plotly); ``mission_html`` hands it to plotly's offline HTML writer, plotly.js
inlined, so that the file opens without a network in any browser. ``qnav fly`` writes it as
``mission.html`` beside the mission's other files; ``qnav view DIR`` writes it from a folder.

What keeps a city's page quick (1,213 blocks, a 158 s flight: about 1.3 MB of data beside
plotly.js's 4.7 MB, drawn in well under a second):

- one trace per kind of thing: every block is in one Mesh3d (its boxes' triangles concatenated,
  each box's corners in its map colour), the shells in another, the tree's edges in one line
  broken by NaN gaps;
- numbers travel as typed arrays (base64 float32, plotly.js's ``{dtype, bdata}``), not JSON
  text: a third of the bytes, and parsed without a JSON number parser;
- the trajectory is thinned to what its drawing needs (``thin_samples``), the path's waypoints
  are kept exactly;
- the animation has at most ``MAX_FRAMES`` frames, and each one replaces only the drone and its
  flown trail (the trail is the flown path simplified to 1 cm, so a frame stays small).

Frames: qnav's world (z up, metres); times in seconds of flight; speeds in m/s.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..base.outputs import OutputFolder
from ..mission.folder import VIEW
from ..mission.results import MissionReport
from .drawing import BOX_CORNER_BITS, box_edge_ends, simplify_polyline, tree_chains

Arrays = Mapping[str, np.ndarray]
"""A mission's arrays by ``mission.npz`` key (``MissionArrays.to_dict()``, an npz, a dict)."""

MAX_FRAMES = 200
"""Most animation frames: each is a redraw of the whole 3-D scene when shown, and its data sits
in the page, so a long flight is shown in coarser steps rather than in more of them."""
FRAMES_PER_SECOND = 10
"""Frames per second of flight for short flights (a 10 s flight gets 101 frames)."""
PLAY_SECONDS = 20.0
"""A flight longer than this plays faster than real time, so that it plays in about this long."""
SAMPLE_STRIDE_S = 0.1
"""The thinned trajectory keeps a sample at least this often, so that its speed colour and its
hover labels keep a tenth of a second's resolution on straight legs."""
MAX_TRAJECTORY_POINTS = 5000
"""...but never more points than this (a longer flight gets a longer stride)."""
LINE_TOLERANCE_M = 0.01
"""How far a drawn line (trajectory, flown trail) may leave the states it stands for (m)."""
SHELL_OPACITY = 0.18
BLOCK_OPACITY = 1.0
SPEED_COLORS = [[0.0, "rgb(48,18,59)"], [0.1, "rgb(65,69,171)"], [0.2, "rgb(70,117,237)"],
                [0.3, "rgb(57,162,252)"], [0.4, "rgb(27,207,212)"], [0.5, "rgb(36,236,166)"],
                [0.6, "rgb(97,252,108)"], [0.7, "rgb(164,252,59)"], [0.8, "rgb(209,232,52)"],
                [0.9, "rgb(243,198,58)"], [1.0, "rgb(254,155,45)"]]
"""The speed's colour scale: turbo (dark blue, slow, to orange, fast), stated here since
plotly.js knows only its own named scales and the page is written without plotly's checks."""
PLOTLY_CONFIG = {"responsive": True, "displaylogo": False, "scrollZoom": True}
DIV_ID = "qnav-mission"
"""The plot's element id (a fixed one: the page is the same for the same mission)."""

TRACES = ("blocks", "shells", "boundary", "tree", "path", "trajectory", "ends", "trail", "drone")
"""The traces' names (``meta``), in the page's order; a mission that stopped early lacks the
traces of the stages it did not reach."""

# A box's 12 triangles over its 8 corners (corner c has x from bit 0, y from bit 1, z from bit 2),
# each wound counter-clockwise seen from outside.
_BOX_TRIANGLES = np.array([
    (0, 2, 1), (1, 2, 3),  # z min
    (4, 5, 6), (5, 7, 6),  # z max
    (0, 1, 4), (1, 5, 4),  # y min
    (2, 6, 3), (3, 6, 7),  # y max
    (0, 4, 2), (2, 4, 6),  # x min
    (1, 3, 5), (3, 7, 5),  # x max
])


class ViewerUnavailable(ImportError):
    """plotly is not installed (the ``view`` or ``plot`` extra)."""


def typed_array(values: Any, dtype: str = "f4") -> dict[str, str]:
    """``values`` as plotly.js's typed-array spec (little-endian base64; ``f4``, ``f8``,
    ``i4``...), its shape given for 2-D arrays: a third of a JSON number list's bytes."""
    array = np.ascontiguousarray(values, dtype=np.dtype(dtype).newbyteorder("<"))
    spec = {"dtype": dtype, "bdata": base64.b64encode(array.tobytes()).decode("ascii")}
    if array.ndim == 2:
        spec["shape"] = f"{array.shape[0]}, {array.shape[1]}"
    return spec


def decode_typed_array(spec: Any) -> np.ndarray:
    """The array back from ``typed_array``'s spec (or a plain list): for tests and readers."""
    if not isinstance(spec, dict):
        return np.asarray(spec)
    array = np.frombuffer(base64.b64decode(spec["bdata"]), np.dtype(spec["dtype"]).newbyteorder("<"))
    if "shape" in spec:
        array = array.reshape([int(n) for n in spec["shape"].split(",")])
    return array


def _xyz(points: np.ndarray, dtype: str = "f4") -> dict[str, dict[str, str]]:
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return {axis: typed_array(points[:, i], dtype) for i, axis in enumerate("xyz")}


def box_mesh(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every box (B, 6: min corner, max corner) as one triangle mesh: vertices (8B, 3), box b's
    corners at 8b..8b+7, and triangles (12B, 3) indexing them."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 6)
    lo, hi = boxes[:, None, :3], boxes[:, None, 3:]
    vertices = np.where(BOX_CORNER_BITS[None].astype(bool), hi, lo).reshape(-1, 3)
    triangles = (_BOX_TRIANGLES[None] + 8 * np.arange(len(boxes))[:, None, None]).reshape(-1, 3)
    return vertices, triangles


def _mesh_trace(boxes: np.ndarray, name: str, meta: str, **style: Any) -> dict[str, Any]:
    vertices, triangles = box_mesh(boxes)
    return {"type": "mesh3d", "name": name, "meta": meta, **_xyz(vertices),
            **{k: typed_array(triangles[:, n], "i4") for n, k in enumerate("ijk")},
            "flatshading": True, "showlegend": True, "hoverinfo": "skip", **style}


def blocks_trace(blocks: np.ndarray, colors: np.ndarray) -> dict[str, Any]:
    """All blocks as one Mesh3d, each box's eight corners in its map colour (0-255 RGB)."""
    rgb = np.clip(np.rint(np.asarray(colors, dtype=float).reshape(-1, 3)), 0, 255).astype(int)
    corner_colors = [f"rgb({r},{g},{b})" for r, g, b in np.repeat(rgb, 8, axis=0).tolist()]
    return _mesh_trace(blocks, f"blocks ({len(blocks):,})", "blocks", vertexcolor=corner_colors,
                       opacity=BLOCK_OPACITY, lighting={"ambient": 0.55, "diffuse": 0.7,
                                                        "specular": 0.05})


def shells_trace(blocks: np.ndarray, margin: float) -> dict[str, Any]:
    """The blocks grown by the judged margin (m), translucent; off until its legend entry is
    clicked (it hides what is inside it)."""
    grown = np.c_[blocks[:, :3] - margin, blocks[:, 3:] + margin]
    return _mesh_trace(grown, f"inflated shells ({margin:g} m)", "shells", color="orange",
                       opacity=SHELL_OPACITY, visible="legendonly")


def _segments(points_a: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Segments a-b as one polyline broken by NaN rows (a line trace's gaps)."""
    gap = np.full_like(points_a, np.nan)
    return np.stack([points_a, points_b, gap], axis=1).reshape(-1, 3)


def _polylines(chains: list[np.ndarray]) -> np.ndarray:
    """Polylines (each (n, 3)) as one, broken by NaN rows."""
    if not chains:
        return np.zeros((0, 3))
    parts = []
    for chain in chains:
        parts += [chain, np.full((1, 3), np.nan)]
    return np.concatenate(parts[:-1])


def boundary_trace(boundary: np.ndarray) -> dict[str, Any]:
    """The world's box as its twelve edges."""
    ends = box_edge_ends(boundary)
    return {"type": "scatter3d", "mode": "lines", "name": "boundary", "meta": "boundary",
            **_xyz(_segments(ends[0::2], ends[1::2])),
            "line": {"color": "rgb(120,120,120)", "width": 2}, "hoverinfo": "skip",
            "connectgaps": False}


def tree_trace(nodes: np.ndarray, parents: np.ndarray) -> dict[str, Any]:
    """The search tree as one line: its chains (``drawing.tree_chains``: every edge once, a
    chain per leaf) separated by gaps."""
    chains = [nodes[chain] for chain in tree_chains(parents)]
    return {"type": "scatter3d", "mode": "lines", "name": f"tree ({len(nodes):,} nodes)",
            "meta": "tree", **_xyz(_polylines(chains)), "connectgaps": False,
            "line": {"color": "rgba(60,110,230,0.45)", "width": 1.5}, "hoverinfo": "skip"}


def path_trace(waypoints: np.ndarray) -> dict[str, Any]:
    """The path through the trajectory's waypoints, exactly (float64), each hoverable."""
    return {"type": "scatter3d", "mode": "lines+markers", "name": f"path ({len(waypoints)} waypoints)",
            "meta": "path", **_xyz(waypoints, "f8"),
            "line": {"color": "rgb(220,30,30)", "width": 2},
            "marker": {"size": 1.5, "color": "rgb(220,30,30)"},
            "customdata": typed_array(np.arange(len(waypoints)), "i4"),
            "hovertemplate": "waypoint %{customdata}<br>(%{x:.2f}, %{y:.2f}, %{z:.2f}) m"
                             "<extra></extra>"}


def thin_samples(t: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Indices of the samples a drawn line keeps: those that hold its shape within
    ``LINE_TOLERANCE_M`` (``drawing.simplify_polyline``) and one at least every
    ``SAMPLE_STRIDE_S`` (or fewer, at most ``MAX_TRAJECTORY_POINTS``), the ends always."""
    n = len(t)
    if n <= 2:
        return np.arange(n)
    dt = float(t[-1] - t[0]) / (n - 1) if t[-1] > t[0] else SAMPLE_STRIDE_S
    stride = max(1, int(round(SAMPLE_STRIDE_S / dt)) if dt > 0 else 1,
                 math.ceil(n / MAX_TRAJECTORY_POINTS))
    keep = np.r_[np.arange(0, n, stride), n - 1, simplify_polyline(pos, LINE_TOLERANCE_M)]
    return np.unique(keep)


def _speed_hover(what: str) -> str:
    return (f"{what}<br>t = %{{customdata[0]:.2f}} s<br>speed %{{customdata[1]:.2f}} m/s"
            "<br>(%{x:.2f}, %{y:.2f}, %{z:.2f}) m<extra></extra>")


def trajectory_trace(t: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> dict[str, Any]:
    """The desired trajectory, thinned (``thin_samples``), coloured by speed with a colour bar;
    each point's hover gives its time and speed."""
    keep = thin_samples(t, pos)
    speed = np.linalg.norm(vel, axis=1)[keep]
    top = max(float(speed.max()), 1e-9)
    return {"type": "scatter3d", "mode": "lines", "name": "trajectory (colour: speed)",
            "meta": "trajectory", **_xyz(pos[keep]),
            "line": {"color": typed_array(speed), "colorscale": SPEED_COLORS, "cmin": 0.0, "cmax": top,
                     "width": 7, "showscale": True,
                     "colorbar": {"title": {"text": "speed (m/s)"}, "thickness": 14, "len": 0.6}},
            "customdata": typed_array(np.c_[t[keep], speed]),
            "hovertemplate": _speed_hover("trajectory")}


def ends_trace(start: np.ndarray, goal: np.ndarray) -> dict[str, Any]:
    """The start (green) and the goal (red), named in their hover labels (not as text in the
    scene: plotly's 3-D text is traced glyph by glyph, slow on a software GL)."""
    return {"type": "scatter3d", "mode": "markers", "name": "start (green), goal (red)",
            "meta": "ends", **_xyz(np.stack([start, goal]), "f8"), "text": ["start", "goal"],
            "marker": {"size": 6, "color": ["rgb(30,170,60)", "rgb(210,30,30)"]},
            "hovertemplate": "%{text}<br>(%{x:.2f}, %{y:.2f}, %{z:.2f}) m<extra></extra>"}


def frame_times(duration: float) -> np.ndarray:
    """The animation's times (s): ``FRAMES_PER_SECOND`` per second of flight, at most
    ``MAX_FRAMES``, the first at 0 and the last at the flight's end."""
    count = min(MAX_FRAMES, math.ceil(duration * FRAMES_PER_SECOND) + 1) if duration > 0 else 1
    return np.linspace(0.0, duration, max(count, 1))


def play_speed(duration: float) -> float:
    """How many times real time the animation plays (1 unless the flight is longer than
    ``PLAY_SECONDS``)."""
    return max(1.0, duration / PLAY_SECONDS)


def _drone_data(t: float, at: np.ndarray, speed: float) -> dict[str, Any]:
    return {"type": "scatter3d", **_xyz(at[None], "f8"), "customdata": [[t, round(speed, 4)]]}


def _trail_data(trail: np.ndarray) -> dict[str, Any]:
    return {"type": "scatter3d", **_xyz(trail)}


def flight_animation(t: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                     first_trace: int) -> tuple[list[dict], list[dict], list[dict], dict]:
    """The flown trail and the drone (traces ``first_trace`` and the next), the frames that move
    them (each replacing only those two: the drone at the frame's state, the trail up to it),
    the slider, and the play and pause buttons."""
    times = frame_times(float(t[-1] - t[0]))
    states = np.minimum(np.searchsorted(t, t[0] + times), len(t) - 1)
    speed = np.linalg.norm(vel, axis=1)
    bends = simplify_polyline(pos, LINE_TOLERANCE_M)  # the trail's points: the flown path's bends
    traces = [
        {"type": "scatter3d", "mode": "lines", "name": "flown", "meta": "trail",
         **_trail_data(pos[:1]), "line": {"color": "rgba(20,20,20,0.8)", "width": 2},
         "hoverinfo": "skip"},
        {"type": "scatter3d", "mode": "markers", "name": "drone", "meta": "drone",
         **_drone_data(float(t[0]), pos[0], float(speed[0])),
         "marker": {"size": 8, "color": "rgb(15,15,15)", "symbol": "diamond",
                    "line": {"color": "white", "width": 1}},
         "hovertemplate": _speed_hover("drone")},
    ]
    frames, steps = [], []
    for n, (time_s, state) in enumerate(zip(times.tolist(), states.tolist())):
        before = bends[bends < state]
        trail = np.concatenate([pos[before], pos[state][None]])
        name = f"{n}"
        frames.append({"name": name, "traces": [first_trace, first_trace + 1],
                       "data": [_trail_data(trail),
                                _drone_data(float(t[state]), pos[state], float(speed[state]))]})
        steps.append({"method": "animate", "label": f"{time_s:.1f}",
                      "args": [[name], {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                                        "transition": {"duration": 0}}]})
    speedup = play_speed(float(times[-1]))
    interval_ms = 1000.0 * (float(times[1] - times[0]) if len(times) > 1 else 0.1) / speedup
    slider = {"active": 0, "steps": steps, "x": 0.08, "len": 0.9, "y": 0.02,
              "currentvalue": {"prefix": "t = ", "suffix": " s", "visible": True},
              "transition": {"duration": 0}, "pad": {"t": 30}}
    buttons = {"type": "buttons", "showactive": False, "x": 0.0, "y": 0.02, "xanchor": "left",
               "yanchor": "top", "direction": "left", "pad": {"t": 55, "r": 10}, "buttons": [
                   {"label": f"Play ({speedup:.3g}x)" if speedup > 1 else "Play", "method": "animate",
                    "args": [None, {"frame": {"duration": round(interval_ms), "redraw": True},
                                    "fromcurrent": True, "mode": "immediate",
                                    "transition": {"duration": 0}}]},
                   {"label": "Pause", "method": "animate",
                    "args": [[None], {"frame": {"duration": 0, "redraw": False},
                                      "mode": "immediate", "transition": {"duration": 0}}]}]}
    return traces, frames, [slider], buttons


def mission_figure(data: Arrays, title: str = "") -> dict[str, Any]:
    """The page's plotly figure as a plain dict (``data``, ``layout``, ``frames``): whatever
    parts of the mission ``data`` has (the map always; the tree, path, trajectory and flight
    when the mission got that far)."""
    boundary = np.asarray(data["boundary"], dtype=float)
    blocks = np.asarray(data["blocks"], dtype=float).reshape(-1, 6)
    traces: list[dict[str, Any]] = []
    if len(blocks):
        traces.append(blocks_trace(blocks, data["colors"]))
        margin = float(data["margin"])
        if math.isfinite(margin) and margin > 0:
            traces.append(shells_trace(blocks, margin))
    traces.append(boundary_trace(boundary))
    if data.get("tree_nodes") is not None and len(data["tree_nodes"]):
        traces.append(tree_trace(np.asarray(data["tree_nodes"], float), data["tree_parents"]))
    if data.get("waypoints") is not None and len(data["waypoints"]):
        traces.append(path_trace(np.asarray(data["waypoints"], float)))
    if data.get("t_des") is not None:
        traces.append(trajectory_trace(data["t_des"], data["pos_des"], data["vel_des"]))
    if data.get("start") is not None and data.get("goal") is not None:
        traces.append(ends_trace(np.asarray(data["start"], float), np.asarray(data["goal"], float)))
    layout = _layout(boundary, title)
    frames: list[dict] = []
    if data.get("t") is not None and len(data["t"]):
        flown, frames, sliders, buttons = flight_animation(
            np.asarray(data["t"], float), np.asarray(data["pos"], float),
            np.asarray(data["vel"], float), first_trace=len(traces))
        traces += flown
        layout.update(sliders=sliders, updatemenus=[buttons])
    return {"data": traces, "layout": layout, "frames": frames}


def _layout(boundary: np.ndarray, title: str) -> dict[str, Any]:
    """The 3-D scene at the map's true proportions, its axes the boundary, legend top left."""
    span = boundary[3:] - boundary[:3]
    ratio = span / span.max()
    axis = {"showbackground": True, "backgroundcolor": "rgb(245,245,245)",
            "gridcolor": "rgb(215,215,215)"}
    scene = {f"{a}axis": {**axis, "title": {"text": f"{a} (m)"},
                          "range": [float(boundary[i]), float(boundary[i + 3])]}
             for i, a in enumerate("xyz")}
    scene.update(aspectmode="manual", aspectratio=dict(zip("xyz", ratio.tolist())),
                 camera={"eye": {"x": -0.9, "y": -1.5, "z": 0.9}})
    return {"title": {"text": html.escape(title), "x": 0.01, "font": {"size": 15}},
            "scene": scene, "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
            "legend": {"x": 0.01, "y": 0.95, "bgcolor": "rgba(255,255,255,0.7)",
                       "itemclick": "toggle"},
            "uirevision": "qnav", "paper_bgcolor": "white", "template": {}}


def mission_html(data: Arrays, title: str = "") -> str:
    """The whole page: plotly.js inlined (it opens offline) and the figure; ViewerUnavailable
    without plotly."""
    try:
        import plotly.io as pio
    except ImportError:
        raise ViewerUnavailable("plotly is not installed (pip install 'qnav[view]')") from None
    figure = mission_figure(data, title)
    page = pio.to_html(figure, include_plotlyjs=True, full_html=True, validate=False,
                       config=PLOTLY_CONFIG, div_id=DIV_ID, auto_play=False,
                       default_width="100%", default_height="100vh")
    heading = f"<title>{html.escape(title or 'qnav mission')}</title>"
    return page.replace("<head>", "<head>" + heading, 1)


def write_view(data: Arrays, folder: OutputFolder, title: str = "") -> str:
    """Write ``mission.html`` into the run's folder (atomically) if plotly is there; the note
    saying which (a missing extra skips the page, never the mission's files)."""
    try:
        page = mission_html(data, title)
    except ViewerUnavailable as err:
        return f"mission.html skipped: {err}"
    folder.write_text(VIEW, page)
    return f"wrote {VIEW} ({len(page.encode()) / 1e6:.1f} MB): open it in a browser"


def mission_title(report: MissionReport) -> str:
    """The page's title line: the map's file name, the status and the report's message."""
    name = Path(report.map).name if report.map else "mission"
    status = getattr(report.status, "value", report.status)
    return f"{name}: {status}: {report.message}" if report.message else f"{name}: {status}"
