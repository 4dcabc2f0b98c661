"""Interactive 3-D viewer of plans: one self-contained HTML file, opened from disk, no server, no network.

Each plan (e.g. ``"baseline"`` and ``"optimized"``) gets its own plotly 3-D scene (orbit, zoom, pan
with the mouse), side by side under one time slider, one play/pause button and one playback speed, so
two plans are compared at the same instant of the weld. Side by side rather than one scene with a
toggle because the question the viewer answers is "how do the two motions differ *at this instant*":
two robots in one scene overlap (they weld the same seam), and a toggle shows only one at a time. The
cameras of the scenes move together (a checkbox unlinks them) and all scenes share the same axis
ranges, so what looks the same is the same.

What is drawn (world frame W, m; :class:`.scene.Scene`): static — the workpiece's box edges, the seam,
the platform centre's path on the floor (z = 0) and the torch tip's whole path; moving — the deck
(filled, with a line from its centre to its front edge marking the platform's x axis), the wheels'
side rectangles, the arm's stick figure (mount, J1..Jn, torch tip), the torch tip and the part of the
seam welded so far (without a problem: the torch path so far). Above each scene, the largest
normalized torque |τ|/τ_max of any joint and of any wheel reached so far.

The page is plotly.js (inlined, about 4.8 MB) plus the frames as one JSON document
(``<script type="application/json" id="viewer-data">``, see :func:`viewer_data`); its own script
restyles the moving traces from that JSON when the slider moves. plotly was chosen because its 3-D
scene gives orbit/zoom/hover for free, is already a dependency, and its whole JS bundle inlines into
one file that needs nothing else.
"""

from __future__ import annotations

import html
import json
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import plotly.offline

from ..model import RobotModel
from ..plan import Plan
from ..problem import Problem
from .output import atomic_file
from .scene import BOX_EDGES, Scene, common_bounds, nearest_samples, plan_scene, welded_cut, welded_part

DEFAULT_MAX_FRAMES = 200  # the frames' JSON stays small beside plotly.js (docs/decisions/0016-viewer-plotly.md)
DECIMALS = 5  # coordinates in the JSON rounded to 10 µm: invisible, and keeps the file small

# The moving traces, in the order they follow the static ones in every scene (the page's script
# restyles them by index, so this order is the contract between Python and JS).
MOVING_TRACES = ("deck", "chassis", "arm", "torch tip", "welded")

AXIS_TITLES = ("world x [m]", "world y [m]", "world z [m]")

_COLORS = {"deck": "#9aa5b1", "chassis": "#3b4652", "arm": "#e8860c", "joints": "#222222", "tip": "#d62728",
           "welded": "#d62728", "seam": "#7f7f7f", "workpiece": "#4a78a8", "torch path": "#1f77b4",
           "platform path": "#2ca02c"}


def viewer_indices(t: np.ndarray, max_frames: int = DEFAULT_MAX_FRAMES) -> np.ndarray:
    """Plan samples (indices into ``t``, s) shown by the viewer: at most ``max_frames``, evenly spread
    in time, first and last included (a sample nearest two frame times is shown once: the page looks
    frames up by time)."""
    t = np.asarray(t, float)
    if max_frames < 2:
        raise ValueError(f"max_frames must be at least 2, got {max_frames}")
    duration = float(t[-1] - t[0])
    if len(t) <= max_frames or duration <= 0:
        return np.arange(len(t))
    return np.unique(nearest_samples(t, np.linspace(t[0], t[-1], max_frames)))


def viewer_scene(plan: Plan, model: RobotModel, problem: Problem | None = None,
                 max_frames: int = DEFAULT_MAX_FRAMES) -> Scene:
    """The :class:`.scene.Scene` of ``plan`` at the viewer's frames (:func:`viewer_indices`)."""
    return plan_scene(plan, model, problem, viewer_indices(plan.t, max_frames))


def _r(a) -> list:
    """Array -> nested lists rounded to :data:`DECIMALS`, NaN -> None (JSON null: a gap in a line)."""
    a = np.round(np.asarray(a, float), DECIMALS)
    obj = a.tolist()
    if not np.isnan(a).any():
        return obj

    def fix(v):
        if isinstance(v, list):
            return [fix(u) for u in v]
        return None if v != v else v
    return fix(obj)


_GAP = np.full(3, np.nan)


def _chassis_lines(scene: Scene) -> np.ndarray:
    """(F, K, 3) one polyline per frame with NaN gaps: the deck outline, a line from the deck's centre
    to the middle of its front edge (so the platform's heading reads at a glance), the four wheels'
    side rectangles."""
    deck = scene.deck  # FL, FR, RR, RL
    centre = deck.mean(1)
    front = (deck[:, 0] + deck[:, 1]) / 2
    gap = np.broadcast_to(_GAP, (scene.n_frames, 1, 3))
    parts = [deck, deck[:, :1], gap, centre[:, None], front[:, None]]
    for w in range(scene.wheels.shape[1]):
        parts += [gap, scene.wheels[:, w], scene.wheels[:, w, :1]]
    return np.concatenate(parts, axis=1)


def _xyz(points: np.ndarray) -> dict:
    p = np.asarray(points, float).reshape(-1, 3)
    return {"x": _r(p[:, 0]), "y": _r(p[:, 1]), "z": _r(p[:, 2])}


def _figure(scene: Scene, ranges: np.ndarray) -> tuple[dict, list[int]]:
    """The plotly figure of ``scene`` at its first frame (so the page shows the robot even before its
    script runs) and the indices of the moving traces."""
    fig = go.Figure()
    line3 = dict(mode="lines", hoverinfo="skip")
    if scene.workpiece is not None:
        edges = np.concatenate([np.vstack([scene.workpiece[a], scene.workpiece[b], _GAP]) for a, b in BOX_EDGES])
        fig.add_trace(go.Scatter3d(name="workpiece", **_xyz(edges), line=dict(color=_COLORS["workpiece"], width=3),
                                   **line3))
    if scene.seam is not None:
        fig.add_trace(go.Scatter3d(name="seam", **_xyz(scene.seam), line=dict(color=_COLORS["seam"], width=4),
                                   **line3))
    floor = np.column_stack([scene.platform_path, np.zeros(len(scene.platform_path))])
    fig.add_trace(go.Scatter3d(name="platform centre (floor)", **_xyz(floor),
                               line=dict(color=_COLORS["platform path"], width=3, dash="dash"), **line3))
    fig.add_trace(go.Scatter3d(name="torch path", **_xyz(scene.torch_path),
                               line=dict(color=_COLORS["torch path"], width=2), **line3))
    n_static = len(fig.data)

    f = 0
    welded = welded_part(welded_cut(scene), f)
    fig.add_trace(go.Mesh3d(name="deck", **_xyz(scene.deck[f]), i=[0, 0], j=[1, 2], k=[2, 3],
                            color=_COLORS["deck"], opacity=0.55, flatshading=True, hoverinfo="skip",
                            showlegend=True, legendgroup="robot"))
    fig.add_trace(go.Scatter3d(name="deck & wheels", **_xyz(_chassis_lines(scene)[f]), legendgroup="robot",
                               line=dict(color=_COLORS["chassis"], width=4), **line3))
    fig.add_trace(go.Scatter3d(name="arm", **_xyz(scene.arm[f]), mode="lines+markers", legendgroup="robot",
                               line=dict(color=_COLORS["arm"], width=9),
                               marker=dict(color=_COLORS["joints"], size=4),
                               text=list(scene.arm_points),
                               hovertemplate="%{text}<br>x %{x:.3f} m<br>y %{y:.3f} m<br>z %{z:.3f} m<extra></extra>"))
    fig.add_trace(go.Scatter3d(name="torch tip", **_xyz(scene.arm[f, -1:]), mode="markers", legendgroup="robot",
                               marker=dict(color=_COLORS["tip"], size=6),
                               hovertemplate="torch tip<br>x %{x:.4f} m<br>y %{y:.4f} m<br>z %{z:.4f} m<extra></extra>"))
    fig.add_trace(go.Scatter3d(name="welded" if scene.seam is not None else "torch path so far",
                               **_xyz(welded), line=dict(color=_COLORS["welded"], width=8), **line3))
    moving = list(range(n_static, len(fig.data)))
    assert len(moving) == len(MOVING_TRACES)

    axes = {name: dict(title=dict(text=title), range=[float(lo), float(hi)], autorange=False)
            for name, title, (lo, hi) in zip(("xaxis", "yaxis", "zaxis"), AXIS_TITLES, ranges)}
    # Fixed ranges, the same for every scene, so the box stays put while the robot moves (autoranged
    # axes would rescale with every frame) and scenes compare. The aspect ratio is "manual" and
    # proportional to the ranges, so one metre is as long on every axis: plotly's aspectmode "data"
    # takes the ratio from the traces' data extents, not from the fixed ranges, and stretches the axes
    # against each other (docs/decisions/0016-viewer-plotly.md).
    extent = ranges[:, 1] - ranges[:, 0]
    aspect = dict(zip("xyz", (extent / extent.max()).tolist()))
    fig.update_layout(
        scene=dict(aspectmode="manual", aspectratio=aspect, camera=dict(eye=dict(x=-1.3, y=-1.5, z=0.9)), **axes),
        margin=dict(l=0, r=0, t=0, b=0), uirevision="viewer",
        legend=dict(x=0, y=1, xanchor="left", yanchor="top", font=dict(size=11), bgcolor="rgba(255,255,255,0.7)"),
    )
    # plotly.io.to_json, not json: it knows numpy and plotly's own types; plain lists were given above,
    # so nothing is base64-encoded and the page's script can read the figure as ordinary JSON.
    return json.loads(fig.to_json()), moving


def viewer_data(scenes: Mapping[str, Scene], title: str = "") -> dict:
    """Everything the page shows, as JSON-ready data (world frame, m; times in s).

    ``plots``: one entry per scene, in order, with ``name``, the plotly ``figure`` at frame 0,
    ``moving`` (indices of the moving traces, in :data:`MOVING_TRACES` order) and per frame f:
    ``t`` (s), ``index`` (the plan sample shown), ``deck`` (4 corners), ``chassis`` (the deck & wheels
    polyline, null = gap), ``arm`` (the scene's ``arm_points``: mount, J1..Jn, the torch tip last),
    ``weld_n`` (how many points of ``weld_line`` are welded), ``weld_end`` (the welded part's last
    point, or null throughout), ``peak_joint``/``peak_wheel`` (largest |τ|/τ_max so far). Top level:
    ``t_range`` [s, s] and the slider's ``step`` (s)."""
    if not scenes:
        raise ValueError("write_viewer needs at least one scene")
    items = list(scenes.items())
    ranges = common_bounds([s for _, s in items])
    plots = []
    for name, sc in items:
        figure, moving = _figure(sc, ranges)
        weld_line, weld_n, weld_end = welded_cut(sc)
        plots.append({
            "name": str(name), "figure": figure, "moving": moving,
            "t": _r(sc.t), "index": [int(i) for i in sc.index],
            "deck": _r(sc.deck), "chassis": _r(_chassis_lines(sc)), "arm": _r(sc.arm),
            "weld_line": _r(weld_line), "weld_n": [int(n) for n in weld_n],
            "weld_end": None if weld_end is None else _r(weld_end),
            "peak_joint": _r(sc.peak_joint), "peak_wheel": _r(sc.peak_wheel),
        })
    t0 = min(float(s.t[0]) for _, s in items)
    t1 = max(float(s.t[-1]) for _, s in items)
    frames = max(s.n_frames for _, s in items)
    # One slider step per frame of the densest scene. A range input only takes min + k·step ≤ max,
    # computed in floating point, so (t1 − t0) / step can come out a hair below the frame count and the
    # slider's end stop a step short (docs/decisions/0016-viewer-plotly.md), hence the step a hair
    # shorter. The page picks, per scene, the last frame at or before the slider's time + half a step.
    step = (t1 - t0) / max(frames - 1, 1) * (1 - 1e-9) if t1 > t0 else 1.0
    return {"title": title, "t_range": [t0, t1], "step": step, "plots": plots}


def _json_script(data: dict) -> str:
    """JSON safe inside a <script> element: "</" would end it early, so it is written "<\\/" (still
    the same JSON string)."""
    return json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def viewer_html(scenes: Mapping[str, Scene], title: str = "") -> str:
    """The viewer page of ``scenes`` (name -> scene, shown left to right) as one HTML string."""
    data = viewer_data(scenes, title)
    plots = "\n".join(
        f'<section class="plot"><h2>{html.escape(p["name"])}</h2>'
        f'<div class="peak" id="peak{i}"></div><div class="gd" id="plot{i}"></div></section>'
        for i, p in enumerate(data["plots"]))
    plotlyjs = plotly.offline.get_plotlyjs().replace("</script", "<\\/script")
    parts = {"TITLE": html.escape(title or "plan viewer"), "PLOTS": plots, "DATA": _json_script(data),
             "PLOTLYJS": plotlyjs, "SYNC": "" if len(data["plots"]) > 1 else ' style="display:none"'}
    # One pass, so nothing substituted (plotly.js, a title) is scanned for placeholders again.
    return re.sub(r"@@(\w+)@@", lambda m: parts[m.group(1)], _PAGE)


def write_viewer(scenes: Mapping[str, Scene], path: str | Path, title: str = "") -> Path:
    """Write the viewer of ``scenes`` (name -> :class:`.scene.Scene`, e.g. ``{"baseline": ...,
    "optimized": ...}``, left to right) to ``path`` (one self-contained HTML file, written atomically);
    returns the path. Build scenes with :func:`viewer_scene` to keep the file small (≤ 200 frames)."""
    page = viewer_html(scenes, title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_file(path, lambda tmp: tmp.write_text(page, encoding="utf-8"))


def write_plan_viewer(plans: Mapping[str, Plan], model: RobotModel, path: str | Path,
                      problem: Problem | None = None, title: str = "",
                      max_frames: int = DEFAULT_MAX_FRAMES) -> Path:
    """Shortcut: :func:`write_viewer` of :func:`viewer_scene` of each plan (name -> plan)."""
    scenes = {name: viewer_scene(plan, model, problem, max_frames) for name, plan in plans.items()}
    return write_viewer(scenes, path, title)


# The page. No external resource of any kind: plotly.js is inlined, fonts are the system's, the icon
# is an empty data: URL (otherwise Chromium asks for favicon.ico).
_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>@@TITLE@@</title>
<style>
  body { margin: 0; font: 14px system-ui, sans-serif; color: #222; }
  header { padding: 6px 12px; border-bottom: 1px solid #ddd; }
  h1 { font-size: 16px; margin: 0 0 4px 0; }
  .controls { display: flex; align-items: center; gap: 10px; }
  #time { flex: 1; }
  #tnow { font-variant-numeric: tabular-nums; min-width: 7em; }
  #plots { display: flex; }
  .plot { flex: 1; min-width: 0; border-right: 1px solid #eee; }
  .plot h2 { font-size: 14px; margin: 4px 10px 0 10px; }
  .peak { margin: 0 10px; font-variant-numeric: tabular-nums; color: #444; }
  .peak .over { color: #c00; font-weight: bold; }
  .gd { height: calc(100vh - 110px); min-height: 400px; }
</style>
</head>
<body>
<header>
  <h1>@@TITLE@@</h1>
  <div class="controls">
    <button id="play" type="button" title="play / pause">&#9654; play</button>
    <input id="time" type="range" aria-label="time">
    <span id="tnow">t = 0.0 s</span>
    <label>speed <select id="speed"></select></label>
    <label@@SYNC@@><input id="sync" type="checkbox" checked> link cameras</label>
  </div>
</header>
<div id="plots">
@@PLOTS@@
</div>
<script type="application/json" id="viewer-data">@@DATA@@</script>
<script>@@PLOTLYJS@@</script>
<script>
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("viewer-data").textContent);
  const slider = document.getElementById("time"), tnow = document.getElementById("tnow");
  const playBtn = document.getElementById("play"), speedSel = document.getElementById("speed");
  const sync = document.getElementById("sync");
  const [t0, t1] = D.t_range, tol = D.step / 2;
  slider.min = t0; slider.max = t1; slider.step = D.step; slider.value = t0;

  // Playback speeds; the default plays the whole plan in about 10 s.
  const speeds = [0.5, 1, 2, 5, 10, 20, 50];
  const dflt = speeds.reduce((a, b) => Math.abs(Math.log(b * 10 / (t1 - t0 || 1))) <
                                      Math.abs(Math.log(a * 10 / (t1 - t0 || 1))) ? b : a);
  for (const s of speeds) speedSel.add(new Option(s + "\\u00d7", s, s === dflt, s === dflt));

  function xyz(points) {
    const x = [], y = [], z = [];
    for (const p of points) {
      if (p === null) { x.push(null); y.push(null); z.push(null); } else { x.push(p[0]); y.push(p[1]); z.push(p[2]); }
    }
    return [x, y, z];
  }
  // Last frame at or before time t (half a slider step of slack), first frame before the start.
  function frameAt(times, t) {
    let lo = 0, hi = times.length - 1;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (times[mid] <= t + tol) lo = mid; else hi = mid - 1; }
    return lo;
  }
  // The moving traces of plot P at frame f, in MOVING_TRACES order: deck, chassis, arm, torch tip, welded.
  function moving(P, f) {
    const arm = P.arm[f];
    const weld = P.weld_line.slice(0, P.weld_n[f]);
    if (P.weld_end !== null) weld.push(P.weld_end[f]);
    const all = [xyz(P.deck[f]), xyz(P.chassis[f]), xyz(arm), xyz([arm[arm.length - 1]]), xyz(weld)];
    return {x: all.map(a => a[0]), y: all.map(a => a[1]), z: all.map(a => a[2])};
  }
  function peakText(P, f) {
    const v = (x) => (x > 1 ? '<span class="over">' + x.toFixed(3) + " (over limit)</span>" : x.toFixed(3));
    return "largest |\\u03c4|/\\u03c4<sub>max</sub> so far: joints " + v(P.peak_joint[f]) +
           ", wheels " + v(P.peak_wheel[f]);
  }

  const plots = D.plots.map((P, i) => ({P: P, div: document.getElementById("plot" + i),
                                        peak: document.getElementById("peak" + i), frame: 0}));
  const viewer = window.viewer = {ready: false, shown: null, plots: plots.map(p => ({div: p.div, moving: p.P.moving,
                                  name: p.P.name, frame: () => p.frame})), show: request};

  async function show(t) {
    tnow.textContent = "t = " + t.toFixed(1) + " s";
    await Promise.all(plots.map(p => {
      const f = frameAt(p.P.t, t);
      p.peak.innerHTML = peakText(p.P, f);
      if (f === p.frame && viewer.shown !== null) return null;
      p.frame = f;
      return Plotly.restyle(p.div, moving(p.P, f), p.P.moving);
    }));
    viewer.shown = t;
  }
  // At most one redraw per animation frame, of the latest time asked for.
  let pending = null;
  function request(t) {
    const first = pending === null;
    pending = t;
    if (first) requestAnimationFrame(() => { const tt = pending; pending = null; show(tt); });
  }

  let playing = false, tPlay = t0, last = null;
  function setPlaying(on) {
    playing = on; last = null;
    playBtn.innerHTML = on ? "&#10074;&#10074; pause" : "&#9654; play";
    if (on) {
      tPlay = parseFloat(slider.value);
      if (tPlay >= t1 - tol) tPlay = t0;
      requestAnimationFrame(tick);
    }
  }
  function tick(now) {
    if (!playing) return;
    // tPlay carries the exact time: the slider's value snaps to its step, smaller than a frame's advance.
    if (last !== null) tPlay = Math.min(t1, tPlay + (now - last) / 1000 * parseFloat(speedSel.value));
    last = now;
    slider.value = tPlay;
    request(tPlay);
    if (tPlay >= t1) setPlaying(false); else requestAnimationFrame(tick);
  }
  playBtn.addEventListener("click", () => setPlaying(!playing));
  slider.addEventListener("input", () => { tPlay = parseFloat(slider.value); request(tPlay); });

  // Linked cameras: an orbit/zoom in one scene is copied to the others.
  let syncing = false;
  function onCamera(i, ev) {
    const cam = ev && ev["scene.camera"];
    if (!cam || syncing || !sync.checked || plots.length < 2) return;
    syncing = true;
    Promise.all(plots.filter((_, j) => j !== i).map(o => Plotly.relayout(o.div, {"scene.camera": cam})))
      .finally(() => { syncing = false; });
  }

  const config = {responsive: true, displaylogo: false, showLink: false, showSendToCloud: false};
  Promise.all(plots.map((p, i) => Plotly.newPlot(p.div, p.P.figure.data, p.P.figure.layout, config).then(gd => {
    gd.on("plotly_relayout", ev => onCamera(i, ev));
    gd.on("plotly_relayouting", ev => onCamera(i, ev));
  }))).then(() => show(t0)).then(() => { viewer.ready = true; });
})();
</script>
</body>
</html>
"""
