"""Labels drawn from cached bitmaps (report/raster_text.py): the pixels matplotlib's own text gives."""

import io

import numpy as np
import pytest
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text

from omniwmr_opt.report.raster_text import CachedText, TextRow


def _canvas(artists_of, face="#9bb7d4"):
    """A small figure with a coloured axes, the artists ``artists_of(fig, ax)`` adds, drawn by Agg: its
    canvas and the (H, W, 4) pixels."""
    fig = Figure(figsize=(3.0, 1.0), dpi=100, facecolor="white")
    ax = fig.add_axes((0.1, 0.1, 0.8, 0.8))
    ax.set_facecolor(face)
    artists_of(fig, ax)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas, np.asarray(canvas.buffer_rgba()).copy()


def _ink_box(pixels: np.ndarray, blank: np.ndarray) -> tuple[int, int, int, int]:
    """The bounding box (rows, columns) of the pixels that differ from the same figure without the text."""
    rows, cols = np.nonzero(np.abs(pixels.astype(int) - blank.astype(int)).max(axis=2))
    return rows.min(), rows.max(), cols.min(), cols.max()


@pytest.mark.parametrize("text, color, kwargs", [
    ("17 %", "black", {"va": "center", "ha": "left"}),
    ("103 %", "#d62728", {"va": "center", "ha": "left"}),
    ("t =  12.3 s", "0.2", {"va": "top", "ha": "center", "family": "monospace"}),
])
def test_cached_text_is_the_text_matplotlib_draws(text, color, kwargs):
    """Composited from its bitmap, the label is the same pixels as the Text drawn by Agg, to the bit (rows
    of the bitmap in the order Agg's draw_image reads them, the place where the text would be)."""
    def add(cls):
        return lambda fig, ax: ax.add_artist(cls(0.3, 0.5, text, transform=ax.transAxes, fontsize=8, color=color,
                                                 **kwargs))

    _, direct = _canvas(add(Text))
    _, cached = _canvas(add(CachedText))
    _, blank = _canvas(lambda fig, ax: None)
    assert not np.array_equal(direct, blank)  # there is text to compare
    np.testing.assert_array_equal(cached, direct)


def test_each_string_is_rendered_once_and_redrawn_from_its_bitmap():
    labels = []

    def add(fig, ax):
        labels.append(CachedText(0.5, 0.5, "5 %", transform=ax.transAxes, fontsize=6))
        ax.add_artist(labels[0])

    canvas, first = _canvas(add)
    label = labels[0]
    for text in ("6 %", "5 %", "6 %", "5 %"):
        label.set_text(text)
        canvas.draw()
    assert len(label._bitmaps) == 2
    np.testing.assert_array_equal(np.asarray(canvas.buffer_rgba()), first)  # "5 %" again, from its bitmap


def test_cached_text_stays_text_on_a_vector_backend():
    fig = Figure(figsize=(2, 1))
    fig.add_artist(CachedText(0.5, 0.5, "42 %", transform=fig.transFigure))
    svg = io.StringIO()
    with rc_context({"svg.fonttype": "none"}):  # text as <text>, not as glyph paths
        fig.savefig(svg, format="svg")
    assert "42 %" in svg.getvalue() and "<image" not in svg.getvalue()


def test_text_row_lays_out_a_monospace_line_where_the_text_would_be():
    """The row of per-character bitmaps covers the same pixels, within a pixel, as the monospace Text of the
    whole string with the row's anchor (centre, top)."""
    text = "optimized  t =  12.3 s"
    _, blank = _canvas(lambda fig, ax: None)
    _, direct = _canvas(lambda fig, ax: ax.add_artist(Text(0.5, 0.9, text, transform=ax.transAxes, fontsize=8,
                                                          family="monospace", ha="center", va="top")))

    def add_row(fig, ax):
        row = TextRow(fig, 0.5, 0.9, len(text), ax.transAxes, fontsize=8)
        row.set_text(text)
        ax.add_artist(row)

    _, row = _canvas(add_row)
    assert np.allclose(_ink_box(row, blank), _ink_box(direct, blank), atol=1)
    inked = lambda px: np.abs(px.astype(int) - blank.astype(int)).max(axis=2) > 64  # noqa: E731
    assert abs(int(inked(row).sum()) - int(inked(direct).sum())) <= 0.05 * inked(direct).sum()


def test_text_row_keeps_its_text_and_its_width():
    fig = Figure()
    row = TextRow(fig, 0.5, 0.5, 6, fig.transFigure, fontsize=8)
    row.set_text("t = 1")
    assert row.get_text() == "t = 1"
    with pytest.raises(ValueError, match="longer"):
        row.set_text("t = 100")


def test_text_row_keeps_its_layout_when_saved_at_another_dpi():
    """Built at the figure's 100 dpi and saved at 200: the row still covers the whole text's pixels there."""
    text = "t =  42.5 s"

    def saved(add) -> np.ndarray:
        fig = Figure(figsize=(3.0, 1.0), dpi=100, facecolor="white")
        ax = fig.add_axes((0.1, 0.1, 0.8, 0.8))
        add(fig, ax)
        buf = io.BytesIO()
        fig.savefig(buf, format="rgba", dpi=200)
        return np.frombuffer(buf.getvalue(), np.uint8).reshape(200, 600, 4)

    def add_row(fig, ax):
        row = TextRow(fig, 0.5, 0.9, len(text), ax.transAxes, fontsize=8)
        row.set_text(text)
        ax.add_artist(row)

    blank = saved(lambda fig, ax: None)
    direct = saved(lambda fig, ax: ax.add_artist(Text(0.5, 0.9, text, transform=ax.transAxes, fontsize=8,
                                                      family="monospace", ha="center", va="top")))
    row = saved(add_row)
    assert np.allclose(_ink_box(row, blank), _ink_box(direct, blank), atol=2)


def test_a_label_restyled_after_its_first_draw_is_drawn_anew():
    """The torque percentage turns red above 100 %: the bitmap of the black one must not be reused, nor the
    one of another size or alignment."""
    label = {}

    def add(fig, ax):
        label["t"] = CachedText(0.3, 0.5, "99 %", transform=ax.transAxes, fontsize=8, color="black")
        ax.add_artist(label["t"])

    canvas, _ = _canvas(add)
    style = {"fontsize": 8, "color": "black"}
    for change in ({"color": "#d62728"}, {"fontsize": 11}, {"ha": "right"}):
        label["t"].set(**change)
        style.update(change)
        canvas.draw()
        _, direct = _canvas(lambda fig, ax: ax.add_artist(Text(0.3, 0.5, "99 %", transform=ax.transAxes, **style)))
        np.testing.assert_array_equal(np.asarray(canvas.buffer_rgba()), direct)
