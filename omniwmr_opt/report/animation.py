"""A plan in 3-D as a GIF or MP4 clip: one matplotlib (mplot3d) panel per plan, side by side.

Each panel draws one :class:`.scene.Scene` (world frame, m): the platform's deck (its front edge
thicker) and four wheels, the arm's stick figure (mount → J1..Jn → torch tip, the torch in orange),
the torch tip, the seam in grey with the part welded so far in red, the workpiece's edges, the
platform centre's whole path faintly on the floor, and an inset with the largest normalized joint
and wheel torque reached so far (% of the limit). The artists are built once and moved frame by
frame (``set_data_3d``, i.e. ``set_data`` + ``set_3d_properties``, and ``set_verts``), over an image
of everything static rendered once, so a frame costs a draw of what moves, not a rebuild.

Typical use (what ``omniwmr-opt animate`` and ``solve`` call)::

    scenes = animation_scenes({"baseline": b, "optimized": o}, problem.model, problem, fps=10.0)
    write_animation(scenes, "animation.gif", fps=10.0, title=problem.name)

In a notebook, ``animation_figure(scenes).animation(fps)`` is a ``FuncAnimation`` to show with
``IPython.display.HTML(anim.to_jshtml())``.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.animation import FFMpegWriter, FuncAnimation
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from PIL import Image

from ..model import RobotModel
from ..plan import Plan
from ..problem import Problem
from .gif import write_indexed_gif
from .raster_text import CachedText, TextRow
from .scene import BOX_EDGES, Scene, common_bounds, frame_indices, plan_scene, welded_cut, welded_part

MAX_CLIP_SECONDS = 10.0  # the default speed-up plays a plan in at most this long
SUFFIXES = (".gif", ".mp4")
# Panel size and resolution: 840 x 400 px for two panels, within a budget of ~2 MB per clip (a GIF grows
# about with the pixels that move); why: docs/decisions/0015-animation-encoding.md
PANEL_SIZE = (4.2, 4.0)  # inches per panel (width, height)
DPI = 100
ZOOM = 1.1  # mplot3d leaves wide margins around its box
INSET = (0.62, 0.80, 0.30, 0.08)  # torque bars, panel (axes) fraction: upper right, where the box leaves room

_COLORS = {
    "deck": "#9bb7d4", "deck_edge": "#2b5d8a", "wheel": "#404040", "path": "#2b5d8a",
    "arm": "#1f3a5f", "torch": "#e08a00", "tip": "#d62728", "seam": "0.6", "welded": "#d62728",
    "workpiece": "0.35", "joint_bar": "#1f77b4", "wheel_bar": "#2ca02c", "over": "#d62728",
}


def default_speed(duration: float, max_seconds: float = MAX_CLIP_SECONDS) -> float:
    """Playback speed-up (≥ 1, never slow motion) that plays ``duration`` s of plan in at most
    ``max_seconds`` s of clip, measured from the first frame to the last."""
    if duration < 0 or max_seconds <= 0:
        raise ValueError(f"need duration >= 0 and max_seconds > 0, got {duration}, {max_seconds}")
    return max(1.0, duration / max_seconds)


def animation_scenes(plans: dict[str, Plan], model: RobotModel, problem: Problem | None = None,
                     fps: float = 10.0, speed: float | None = None) -> dict[str, Scene]:
    """One :class:`Scene` per plan (same keys, e.g. ``"baseline"``, ``"optimized"``), sampled for a
    clip at ``fps`` frames/s that plays the plans ``speed`` times faster than real time; ``None``
    (``output.animation_speed: null``) is :func:`default_speed` of the longest plan."""
    if not plans:
        raise ValueError("no plans to animate")
    if speed is None:
        speed = default_speed(max(p.duration for p in plans.values()))
    return {name: plan_scene(plan, model, problem, frame_indices(plan.t, fps, speed))
            for name, plan in plans.items()}


@dataclass(eq=False)
class AnimationFigure:
    """The drawn figure of :func:`animation_figure`.

    ``update(k)`` moves every panel to clip frame k (0 ≤ k < ``n_frames``; a scene with fewer
    frames holds its last one) and returns the moved artists. ``artists[name]`` holds each panel's
    artists by role: ``"arm"`` (Line3D through mount, J1..Jn), ``"torch"`` (Line3D Jn → tip),
    ``"tip"`` (Line3D, one marker), ``"deck_outline"`` (Line3D, closed FL, FR, RR, RL, FL),
    ``"deck"``/``"wheels"`` (Poly3DCollection), ``"welded"`` (Line3D), ``"title"`` (Text), ``"bars"``
    (joint, wheel Rectangles) and ``"bar_text"`` (Text); coordinates are world, m.
    """

    fig: Figure
    axes: dict
    artists: dict[str, dict]
    n_frames: int
    update: Callable[[int], list]

    def animation(self, fps: float = 10.0) -> FuncAnimation:
        """A ``FuncAnimation`` playing the frames at ``fps`` frames/s (notebooks: ``to_jshtml()``)."""
        return FuncAnimation(self.fig, self.update, frames=self.n_frames, interval=1000.0 / fps, blit=False,
                             repeat=True)


def clip_speed(scene: Scene, fps: float) -> float:
    """How many times faster than real time ``scene`` plays at ``fps`` frames/s (plan s per clip s)."""
    if scene.n_frames < 2:
        return 1.0
    return float(scene.t[-1] - scene.t[0]) / ((scene.n_frames - 1) / fps)


def animation_figure(scenes: dict[str, Scene], title: str = "", fps: float | None = None,
                     panel_size: tuple[float, float] = PANEL_SIZE, dpi: float = DPI) -> AnimationFigure:
    """Draw ``scenes`` side by side (one 3-D panel each, keys as panel names, all at one scale) at
    frame 0. ``title`` goes above the panels, with the playback speed when ``fps`` is given.

    What does not move (axes, grid, workpiece, seam, platform path, titles) is rendered once into an
    image behind the panels, at this figure size and ``dpi``; each frame then draws only the robot,
    the welded part, the times and the torque bars on transparent 3-D axes with the same projection
    (drawing the 3-D axes' ticks and labels is most of a full frame's cost:
    docs/decisions/0015-animation-encoding.md).
    """
    if not scenes:
        raise ValueError("no scenes to animate")
    names = list(scenes)
    fig = Figure(figsize=(panel_size[0] * len(names), panel_size[1]), dpi=dpi, facecolor="white")
    # No pyplot (nothing global, nothing to close) and matplotlib's base canvas, whose draw() does
    # nothing: FuncAnimation draws the figure after each frame and the writer's savefig draws it again.
    # One box for all panels, so that equal lengths look equal across them too.
    box = common_bounds(scenes.values())
    heading = title
    if fps is not None:
        speeds = sorted({round(clip_speed(s, fps), 2) for s in scenes.values()})
        played = " / ".join(f"{v:g}×" for v in speeds)
        heading = f"{title}  ({played} real time)" if title else f"{played} real time"
    suptitle = fig.suptitle(heading, fontsize=9) if heading else None
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.0, top=0.93 if heading else 0.97, wspace=0.08)

    static = [fig.add_subplot(1, len(names), j + 1, projection="3d") for j in range(len(names))]
    moving = [fig.add_axes(ax.get_position(original=True), projection="3d") for ax in static]
    for name, ax_s, ax_m in zip(names, static, moving):
        _frame_axes(ax_s, box)
        _frame_axes(ax_m, box)
        _draw_static(ax_s, scenes[name])
        ax_m.set_axis_off()  # no panes, grid or ticks: those are in the background image
        ax_m.patch.set_visible(False)
    for ax in moving:
        ax.set_visible(False)
    background = _render_rgba(fig)
    for ax in static:
        ax.remove()
    if suptitle is not None:
        suptitle.set_visible(False)  # it is in the background image
    back = fig.add_axes((0.0, 0.0, 1.0, 1.0), zorder=-1)
    back.imshow(background, interpolation="nearest", aspect="auto")
    back.set_axis_off()

    axes, artists, updates = {}, {}, []
    for name, ax in zip(names, moving):
        ax.set_visible(True)
        axes[name] = ax
        artists[name], upd = _draw_moving(ax, name, scenes[name])
        updates.append(upd)
    n_frames = max(s.n_frames for s in scenes.values())

    def update(k: int) -> list:
        moved = []
        for upd in updates:
            moved += upd(k)
        return moved

    update(0)
    return AnimationFigure(fig=fig, axes=axes, artists=artists, n_frames=n_frames, update=update)


def _render_rgba(fig: Figure) -> np.ndarray:
    """The figure as it is now, (H, W, 4) uint8 pixels at its own dpi."""
    buf = io.BytesIO()
    fig.savefig(buf, format="rgba", dpi=fig.dpi)
    w, h = (int(round(v)) for v in fig.bbox.size)
    return np.frombuffer(buf.getbuffer(), np.uint8).reshape(h, w, 4).copy()


def _frame_axes(ax, box: np.ndarray) -> None:
    """Limits, equal scale and view of a panel: identical for its static and its moving axes."""
    # Depth sorting of mplot3d mixes up lines and translucent polygons from frame to frame (the arm
    # flickers behind the deck); a fixed drawing order reads better for this scene.
    ax.computed_zorder = False
    ax.set_xlim(*box[0])
    ax.set_ylim(*box[1])
    ax.set_zlim(*box[2])
    ax.set_box_aspect(box[:, 1] - box[:, 0], zoom=ZOOM)  # equal scale on x, y, z
    ax.view_init(elev=22, azim=-125)


def _draw_static(ax, scene: Scene) -> None:
    """A panel's axes and what does not move: workpiece edges, seam, platform centre path."""
    for label, setter in (("world x [m]", ax.set_xlabel), ("world y [m]", ax.set_ylabel),
                          ("world z [m]", ax.set_zlabel)):
        setter(label, fontsize=7, labelpad=-4)
    ax.tick_params(labelsize=6, pad=-2)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_pane_color((0.96, 0.96, 0.96, 1.0))  # opaque, plain panes: fewer colours, smaller GIF
    if scene.workpiece is not None:
        edges = [scene.workpiece[[a, b]] for a, b in BOX_EDGES]
        ax.add_collection3d(Line3DCollection(edges, colors=_COLORS["workpiece"], linewidths=0.8, zorder=1))
    # Without a problem there is no seam: the torch's own path stands in for it.
    seam = scene.seam if scene.seam is not None else scene.torch_path
    ax.plot(*seam.T, color=_COLORS["seam"], lw=2.5, zorder=2)
    pp = scene.platform_path
    ax.plot(pp[:, 0], pp[:, 1], np.zeros(len(pp)), color=_COLORS["path"], lw=0.8, ls=":", alpha=0.6, zorder=2)
    # the frame of the torque inset (the bars move: :func:`_draw_moving`)
    inset = ax.inset_axes(INSET)
    _inset_limits(inset)
    inset.set_yticks([1, 0], ["joints", "wheels"], fontsize=6)
    inset.set_xticks([0, 50, 100], ["0", "50", "100 %"], fontsize=6)
    inset.tick_params(length=2, pad=1)
    inset.set_facecolor("white")
    inset.set_title("peak |τ|/τ_max so far", fontsize=6, pad=2)


def _inset_limits(inset) -> None:
    """Bars at y = 1 (joints) and 0 (wheels), x in % of the limit: the same in both layers."""
    inset.set_xlim(0, 100)
    inset.set_ylim(-0.5, 1.5)


def _draw_moving(ax, name: str, scene: Scene):
    """A panel's moving artists (robot, welded part, time, torque bars); returns (artists, update(k))."""
    welded, = ax.plot([], [], [], color=_COLORS["welded"], lw=2.5, zorder=3)
    wheels = Poly3DCollection(list(scene.wheels[0]), facecolors=_COLORS["wheel"], edgecolors=_COLORS["wheel"],
                              linewidths=0.5, zorder=4)
    ax.add_collection3d(wheels)
    deck = Poly3DCollection([scene.deck[0]], facecolors=_COLORS["deck"], edgecolors="none", alpha=0.6, zorder=5)
    ax.add_collection3d(deck)
    deck_outline, = ax.plot([], [], [], color=_COLORS["deck_edge"], lw=0.8, zorder=6)
    front, = ax.plot([], [], [], color=_COLORS["deck_edge"], lw=2.5, zorder=6)
    arm, = ax.plot([], [], [], color=_COLORS["arm"], lw=2.0, marker="o", ms=3.5, mfc="white", mew=1.0, zorder=7)
    torch, = ax.plot([], [], [], color=_COLORS["torch"], lw=2.0, zorder=8)
    tip, = ax.plot([], [], [], ls="none", marker="o", ms=4.5, color=_COLORS["tip"], zorder=9)
    # the clock and the percentages from bitmaps rendered once per character or value: text rendering was
    # two thirds of a frame's time (raster_text.py)
    titles = [f"{name}  t = {t:5.1f} s" for t in scene.t]
    title = TextRow(ax.figure, 0.5, 0.97, max(map(len, titles), default=1), ax.transAxes, fontsize=8)
    ax.add_artist(title)

    # inset: largest |τ|/τ_max reached so far, joints and wheels, as bars on 0..100 %
    inset = ax.inset_axes(INSET)
    _inset_limits(inset)
    inset.set_axis_off()  # its ticks and frame are in the background image
    bar_colors = (_COLORS["joint_bar"], _COLORS["wheel_bar"])
    bars = inset.barh([1, 0], [0.0, 0.0], height=0.7, color=bar_colors)
    bar_text = [inset.add_artist(CachedText(102, y, "", fontsize=6, va="center", ha="left", clip_on=False))
                for y in (1, 0)]

    n = scene.n_frames
    cut = welded_cut(scene)

    def update(k: int) -> list:
        i = min(k, n - 1)  # a shorter plan holds its last frame
        d = scene.deck[i]
        deck_outline.set_data_3d(*d[[0, 1, 2, 3, 0]].T)
        front.set_data_3d(*d[[0, 1]].T)  # FL -> FR: the platform's heading
        deck.set_verts([d])
        wheels.set_verts(list(scene.wheels[i]))
        a = scene.arm[i]
        arm.set_data_3d(*a[:-1].T)
        torch.set_data_3d(*a[-2:].T)
        tip.set_data_3d(*a[-1:].T)
        welded.set_data_3d(*welded_part(cut, i).T)
        title.set_text(titles[i])
        moved = [deck_outline, front, deck, wheels, arm, torch, tip, welded, title]
        for bar, color, text, value in zip(bars, bar_colors, bar_text, (scene.peak_joint[i], scene.peak_wheel[i])):
            pct = 100.0 * float(value)
            bar.set_width(min(pct, 100.0))
            bar.set_color(_COLORS["over"] if pct > 100.0 else color)
            text.set_text(f"{pct:.0f} %")
            text.set_color(_COLORS["over"] if pct > 100.0 else "black")
            moved += [bar, text]
        return moved

    art = {"arm": arm, "torch": torch, "tip": tip, "deck_outline": deck_outline, "front": front, "deck": deck,
           "wheels": wheels, "welded": welded, "title": title, "bars": list(bars), "bar_text": bar_text}
    return art, update


def _swatches(width: int, height: int = 8) -> np.ndarray:
    """(height, width, 4) uint8 strip of the drawing's colours, for the GIF palette."""
    rgba = (np.array([to_rgba(c) for c in _COLORS.values()]) * 255).round().astype(np.uint8)
    return np.repeat(rgba, -(-width // len(rgba)), axis=0)[:width][None].repeat(height, axis=0)


def gif_palette(first: np.ndarray, last: np.ndarray) -> Image.Image:
    """One palette of 255 colours for a whole clip, from its ``first`` and ``last`` frame ((H, W, 4) uint8; the
    last one holds the welded seam and the longest torque bars) and every colour drawn (thin bars get few
    pixels).

    Each frame's own palette (what Pillow picks) fills all 256 colours with a 3-D plot's anti-aliasing:
    every frame then differs from the last almost everywhere and is stored whole. With one palette an
    unchanged pixel keeps its index, and :func:`.gif.write_indexed_gif` stores it as the free 256th (transparent) index:
    a frame costs about what moved (docs/decisions/0015-animation-encoding.md)."""
    strip = np.concatenate([first, last, _swatches(first.shape[1])])[..., :3]
    return Image.fromarray(np.ascontiguousarray(strip), "RGB").quantize(colors=255, method=Image.Quantize.MEDIANCUT)


def frame_renderer(drawn: AnimationFigure) -> Callable[[int], np.ndarray]:
    """``render(k)``: frame k of the clip, (H, W, 4) uint8 (a view valid until the next call), drawn by
    blitting: the figure without its moving panels is rendered once, here, and each frame restores that
    image and draws only the moving panels on it (what a full redraw gives, without re-rendering the
    background image)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = drawn.fig
    canvas = FigureCanvasAgg(fig)
    moving = list(drawn.axes.values())
    for ax in moving:
        ax.set_visible(False)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    for ax in moving:
        ax.set_visible(True)
    renderer = canvas.get_renderer()

    def render(k: int) -> np.ndarray:
        drawn.update(k)
        canvas.restore_region(background)
        for ax in moving:
            ax.draw(renderer)
        return np.asarray(canvas.buffer_rgba())

    return render


def rendered_frames(drawn: AnimationFigure):
    """The clip's frames in order, (H, W, 4) uint8 each (a view valid until the next one): :func:`frame_renderer`."""
    render = frame_renderer(drawn)
    for k in range(drawn.n_frames):
        yield render(k)


def write_gif(drawn: AnimationFigure, path: Path, fps: float, progress: Callable[[], None] = lambda: None) -> None:
    """``drawn``'s frames as a GIF at ``fps`` frames/s, in one fixed palette without dithering
    (:func:`gif_palette`, from the blitted first and last frames), each frame after the first stored as
    what changed (:func:`.gif.write_indexed_gif`); ``progress()`` after each frame."""
    render = frame_renderer(drawn)
    n = drawn.n_frames
    last = render(n - 1).copy()
    first = render(0).copy()
    palette = gif_palette(first, last)

    def indexed():
        for k in range(n):
            rgba = first if k == 0 else last if k == n - 1 else render(k)
            yield np.asarray(Image.fromarray(rgba[..., :3]).quantize(palette=palette, dither=Image.Dither.NONE))
            progress()

    write_indexed_gif(path, indexed(), palette.getpalette(), duration_ms=int(round(1000 / fps)))


def write_animation(scenes: dict[str, Scene], path: str | Path, fps: float = 10.0, progress: bool = True,
                    title: str = "", panel_size: tuple[float, float] = PANEL_SIZE, dpi: float = DPI) -> Path:
    """Render ``scenes`` side by side (see :func:`animation_figure`) to ``path`` at ``fps`` frames/s:
    ``.gif`` (Pillow, :func:`write_gif`) or ``.mp4`` (H.264 by the ``imageio-ffmpeg`` binary). The scenes'
    frames are the clip's frames, so sample them for this ``fps`` (:func:`animation_scenes`). A tqdm bar
    counts the rendered frames unless ``progress`` is False. Returns the path."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(f"{path}: unsupported animation format {path.suffix!r}; use one of {', '.join(SUFFIXES)}")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    drawn = animation_figure(scenes, title=title, fps=fps, panel_size=panel_size, dpi=dpi)
    path.parent.mkdir(parents=True, exist_ok=True)
    from tqdm.auto import tqdm

    with tqdm(total=drawn.n_frames, desc=f"rendering {path.name}", unit="frame", disable=not progress) as bar:
        if suffix == ".gif":
            write_gif(drawn, path, fps, lambda: bar.update(1))
            return path
        import imageio_ffmpeg  # only needed for MP4

        # matplotlib looks for "ffmpeg" on PATH; the pip package ships its own binary.
        writer = FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
        with rc_context({"animation.ffmpeg_path": imageio_ffmpeg.get_ffmpeg_exe()}):
            drawn.animation(fps).save(path, writer=writer, dpi=dpi, progress_callback=lambda i, n: bar.update(1))
    return path


def animate_plans(plans: dict[str, Plan], path: str | Path, model: RobotModel, problem: Problem | None = None,
                  fps: float = 10.0, speed: float | None = None, progress: bool = True, title: str | None = None) -> Path:
    """:func:`animation_scenes` then :func:`write_animation`: the plans (e.g. ``{"baseline": b,
    "optimized": o}``) side by side at ``fps`` frames/s, ``speed`` times real time (None: the longest
    plays in at most 10 s). ``title`` defaults to the problem's name."""
    scenes = animation_scenes(plans, model, problem, fps=fps, speed=speed)
    if title is None:
        title = problem.name if problem is not None else ""
    return write_animation(scenes, path, fps=fps, progress=progress, title=title)
