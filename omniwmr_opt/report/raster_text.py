"""Labels drawn from bitmaps rendered once, for a clip whose labels change every frame among few values.

matplotlib's Agg renders a text glyph by glyph, through FreeType, on every draw: in a clip of 101 frames
the three labels that change (the clock, two percentages) took two thirds of a frame's rendering
(docs/decisions/0034-cached-labels-deferred-store.md). :class:`CachedText` renders each distinct string (at
its colour and place) once, on a scratch canvas of the figure's size, and then draws that bitmap.
:class:`TextRow` lays a monospace string out as one such text per character, so that a clock costs a bitmap
per digit and value, not a rendering per frame. On any other renderer (a PDF, an SVG) they draw as text.
"""

from __future__ import annotations

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import RendererAgg
from matplotlib.colors import to_rgba
from matplotlib.text import Text
from matplotlib.transforms import offset_copy


MAX_BITMAPS = 256  # per label: a clock cell needs 12, a percentage about a hundred


class CachedText(Text):
    """A :class:`matplotlib.text.Text` that, on Agg, draws each distinct (string, colour, alpha, display
    position, canvas) from a bitmap it rendered once: the same glyphs, composited instead of rasterized
    again."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._bitmaps: dict[tuple, tuple[np.ndarray, int, int] | None] = {}

    def _key(self, renderer: RendererAgg) -> tuple:
        """Everything the pixels depend on: the string, its look, its place, the clip and the canvas."""
        x, y = self.get_transform().transform(self.get_unitless_position())
        clip_box = self.get_clip_box()
        return (self.get_text(), to_rgba(self.get_color()), self.get_alpha(), hash(self.get_fontproperties()),
                self.get_rotation(), self.get_rotation_mode(), self.get_horizontalalignment(),
                self.get_verticalalignment(), self.get_linespacing(), self.get_wrap(), self.get_usetex(),
                id(self.get_bbox_patch()), tuple(map(id, self.get_path_effects())), self.get_clip_on(),
                None if clip_box is None else tuple(clip_box.bounds), id(self.get_clip_path()),
                round(float(x), 6), round(float(y), 6), renderer.width, renderer.height, renderer.dpi)

    def _render(self, renderer: RendererAgg) -> tuple[np.ndarray, int, int] | None:
        """The text's pixels drawn alone on a transparent canvas of ``renderer``'s size: (RGBA rows bottom
        up, as ``draw_image`` reads them; left and bottom pixel), or None when it has no ink (blanks)."""
        scratch = RendererAgg(renderer.width, renderer.height, renderer.dpi)
        super().draw(scratch)
        self._renderer = renderer  # Text keeps the renderer it drew on: not the scratch canvas's megabytes
        rgba = np.asarray(scratch.buffer_rgba())
        rows, cols = np.nonzero(rgba[..., 3].any(axis=1))[0], np.nonzero(rgba[..., 3].any(axis=0))[0]
        if not len(rows):
            return None
        top, bottom, left, right = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        return rgba[top:bottom, left:right][::-1].copy(), int(left), int(renderer.height - bottom)

    def draw(self, renderer) -> None:
        if not isinstance(renderer, RendererAgg):  # a vector backend: text stays text
            super().draw(renderer)
            return
        if not self.get_visible() or self.get_text() == "":
            return
        key = self._key(renderer)
        if key not in self._bitmaps:
            if len(self._bitmaps) >= MAX_BITMAPS:  # a label that keeps moving: no cache without bound
                self._bitmaps.clear()
            self._bitmaps[key] = self._render(renderer)
        bitmap = self._bitmaps[key]
        if bitmap is not None:
            pixels, left, bottom = bitmap
            gc = renderer.new_gc()
            renderer.draw_image(gc, left, bottom, pixels)
            gc.restore()
        self.stale = False


class TextRow(Artist):
    """A one-line monospace label of up to ``width`` characters, centred at (``x``, ``y``) of ``transform``
    with its top there (as ``va="top"``), each character cell a :class:`CachedText` (``text_kwargs``:
    ``fontsize``, ``color``, ...; the family is monospace). ``set_text``/``get_text`` as a Text's. The cells
    are placed for the dpi they are drawn at (hinted advances do not scale with it)."""

    zorder = 3  # a Text's

    def __init__(self, fig, x: float, y: float, width: int, transform, **text_kwargs):
        super().__init__()
        self._text = ""
        self._width = width
        self._anchor = transform
        self._placed_at = None  # the dpi the cells are placed for
        text_kwargs = {**text_kwargs, "family": "monospace"}  # the layout needs one advance for every character
        self._cells = [CachedText(x, y, "", transform=transform, ha="center", va="baseline", **text_kwargs)
                       for _ in range(width)]
        self._prop = self._cells[0].get_fontproperties()  # measured as drawn (size, weight, ...)
        self.set_figure(fig)
        for cell in self._cells:
            cell.set_figure(fig)

    def _place(self, dpi: float) -> None:
        """Each cell at its place for ``dpi``: the monospace advance (a run's width over its length) apart,
        on the baseline an ascent below the row's top."""
        if self._placed_at == dpi:
            return
        measure = RendererAgg(1, 1, dpi)
        wide, _, _ = measure.get_text_width_height_descent("0" * 20, self._prop, False)
        narrow, _, _ = measure.get_text_width_height_descent("0" * 10, self._prop, False)
        advance = (wide - narrow) / 10.0
        _, height, descent = measure.get_text_width_height_descent("Ag0123456789", self._prop, False)
        for i, cell in enumerate(self._cells):
            cell.set_transform(offset_copy(self._anchor, fig=self.figure, x=(i - (self._width - 1) / 2) * advance,
                                           y=descent - height, units="dots"))
        self._placed_at = dpi

    def set_text(self, text: str) -> None:
        """Show ``text`` (at most the row's width), left-aligned in the row."""
        if len(text) > self._width:
            raise ValueError(f"{text!r} is longer than the row's {self._width} characters")
        self._text = text
        for cell, char in zip(self._cells, text.ljust(self._width)):
            cell.set_text(char.strip())
        self.stale = True

    def get_text(self) -> str:
        return self._text

    def draw(self, renderer) -> None:
        if not self.get_visible():
            return
        self._place(renderer.dpi)
        for cell in self._cells:
            cell.draw(renderer)
        self.stale = False


__all__ = ["CachedText", "TextRow"]
