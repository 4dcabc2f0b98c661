"""An animated GIF from palette-indexed frames that share one palette.

Each frame after the first stores only the rectangle in which it differs from the one before, its
unchanged pixels as the transparent index, and a frame equal to the one before lengthens that frame's
display instead: what Pillow's ``save(..., optimize=True)`` stores for such frames. Pillow finds the
changes by converting every frame back to RGB (about 3 ms a frame at 840 x 400 px, 0.3 s of case 2's
clip); here they are one comparison of index arrays. The compression of each rectangle is Pillow's own
(:func:`PIL.GifImagePlugin.getdata`); why: docs/decisions/0035-heap-frozen-gif-deltas.md.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from PIL import GifImagePlugin, Image

TRANSPARENT = 255  # the index no frame uses: a palette of at most 255 colours leaves it free
DO_NOT_DISPOSE = 1  # GIF disposal method: the next frame is drawn over this one


def gif_header(width: int, height: int, palette: bytes | list[int], loop: int = 0) -> bytes:
    """GIF89a header: the logical screen (``width`` x ``height`` px), a global colour table of 256 entries
    (``palette``: R, G, B bytes of up to 255 colours, the rest black) and the Netscape loop count
    (0: forever)."""
    table = bytes(palette)[:3 * TRANSPARENT].ljust(768, b"\0")
    screen = struct.pack("<HHBBB", width, height, 0xF7, 0, 0)  # global table, 8 bits a colour, 256 entries
    looping = b"!\xff\x0bNETSCAPE2.0\x03\x01" + struct.pack("<H", loop) + b"\0"
    return b"GIF89a" + screen + table + looping


def _frame_bytes(indices: np.ndarray, offset: tuple[int, int], duration_ms: int, transparent: bool) -> bytes:
    """One frame's graphic control extension, image descriptor and compressed data: ``indices`` (h, w)
    uint8 placed at ``offset`` (x, y) px, shown for ``duration_ms`` (GIF keeps centiseconds)."""
    h, w = indices.shape
    im = Image.frombytes("P", (w, h), indices.tobytes())
    params = {"duration": duration_ms, "disposal": DO_NOT_DISPOSE}
    if transparent:
        params["transparency"] = TRANSPARENT
    return b"".join(GifImagePlugin.getdata(im, offset, **params))


def changed_box(before: np.ndarray, after: np.ndarray) -> tuple[slice, slice] | None:
    """The smallest (rows, columns) rectangle holding every pixel where ``after`` differs from ``before``;
    None when they are equal."""
    diff = before != after
    rows, cols = np.flatnonzero(diff.any(axis=1)), np.flatnonzero(diff.any(axis=0))
    if rows.size == 0:
        return None
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1)


def write_indexed_gif(path: str | Path, frames: Iterable[np.ndarray], palette: bytes | list[int],
                      duration_ms: int, loop: int = 0) -> int:
    """Write ``frames`` ((H, W) uint8 palette indices, all below :data:`TRANSPARENT`, the same size) as an
    animated GIF at ``path`` in ``palette`` (R, G, B of at most 255 colours), each shown ``duration_ms``,
    looping ``loop`` times (0: forever). Returns the number of frames stored (equal neighbours merged)."""
    stored, previous, pending = 0, None, None  # pending: the last frame's (indices, offset, ms, transparent)
    with open(path, "wb") as fp:
        for frame in frames:
            frame = np.asarray(frame, np.uint8)
            if int(frame.max(initial=0)) >= TRANSPARENT:
                raise ValueError(f"a frame uses index {TRANSPARENT}, which the clip keeps for transparency")
            if previous is None:
                fp.write(gif_header(frame.shape[1], frame.shape[0], palette, loop))
                pending = (frame.copy(), (0, 0), duration_ms, False)
                previous = frame.copy()
                continue
            if frame.shape != previous.shape:
                raise ValueError(f"frames differ in size: {frame.shape} after {previous.shape}")
            box = changed_box(previous, frame)
            if box is None:  # shown on: the frame before lasts longer
                pending = (pending[0], pending[1], pending[2] + duration_ms, pending[3])
                continue
            fp.write(_frame_bytes(*pending))
            stored += 1
            rows, cols = box
            new = frame[box]
            pending = (np.where(new == previous[box], np.uint8(TRANSPARENT), new), (cols.start, rows.start), duration_ms,
                       True)
            previous[box] = new
        if pending is None:
            raise ValueError("a GIF needs at least one frame")
        fp.write(_frame_bytes(*pending))
        fp.write(b";")
    return stored + 1


__all__ = ["TRANSPARENT", "changed_box", "gif_header", "write_indexed_gif"]
