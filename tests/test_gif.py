"""The GIF writer stores each frame as what changed, and a decoder (Pillow's reader) gives back every frame.

The frames are read back through Pillow's GIF decoder, which composites each stored rectangle over the
frame before it: a rectangle placed at the wrong offset, a changed pixel left transparent, an unchanged
one not, or a lost frame duration fails.
"""

import numpy as np
import pytest
from PIL import Image

from omniwmr_opt.report.gif import TRANSPARENT, changed_box, write_indexed_gif

PALETTE = bytes(np.random.default_rng(1).integers(0, 256, 3 * 255, dtype=np.uint8))


def read_back(path):
    """Every displayed frame as palette colours (H, W, 3) and its duration, ms."""
    colours = np.frombuffer(PALETTE, np.uint8).reshape(-1, 3)
    out = []
    with Image.open(path) as gif:
        for i in range(gif.n_frames):
            gif.seek(i)
            out.append((np.asarray(gif.convert("RGB")).copy(), gif.info["duration"]))
    return out, colours


def moving_square(n: int, size=(40, 64)) -> list[np.ndarray]:
    """A background of many indices with a 6 x 9 px square of index 7 moving across it."""
    base = (np.arange(size[0] * size[1]).reshape(size) % 200).astype(np.uint8)
    frames = []
    for k in range(n):
        f = base.copy()
        f[5 + k:11 + k, 3 + 4 * k:12 + 4 * k] = 7
        frames.append(f)
    return frames


def test_frames_read_back_as_written(tmp_path):
    frames = moving_square(6)
    n = write_indexed_gif(tmp_path / "a.gif", frames, PALETTE, duration_ms=120)
    shown, colours = read_back(tmp_path / "a.gif")
    assert n == len(shown) == 6
    for (rgb, ms), f in zip(shown, frames):
        np.testing.assert_array_equal(rgb, colours[f])
        assert ms == 120


def test_equal_frames_lengthen_the_one_before(tmp_path):
    a, b = moving_square(2)
    n = write_indexed_gif(tmp_path / "a.gif", [a, a, a, b, b], PALETTE, duration_ms=100)
    shown, colours = read_back(tmp_path / "a.gif")
    assert n == len(shown) == 2
    assert [ms for _, ms in shown] == [300, 200]
    np.testing.assert_array_equal(shown[1][0], colours[b])


def test_a_delta_frame_stores_only_the_changed_rectangle(tmp_path):
    a, b = moving_square(2)
    rows, cols = changed_box(a, b)
    changed = np.argwhere(a != b)
    assert (rows.start, rows.stop, cols.start, cols.stop) == (
        changed[:, 0].min(), changed[:, 0].max() + 1, changed[:, 1].min(), changed[:, 1].max() + 1)
    assert changed_box(a, a.copy()) is None
    write_indexed_gif(tmp_path / "a.gif", [a, b], PALETTE, duration_ms=100)
    with Image.open(tmp_path / "a.gif") as gif:
        gif.seek(1)
        assert gif.dispose_extent == (cols.start, rows.start, cols.stop, rows.stop)
    data = (tmp_path / "a.gif").read_bytes()
    controls = [data[i:i + 8] for i in range(len(data)) if data.startswith(b"!\xf9\x04", i)]
    assert len(controls) == 2
    assert controls[0][3] & 1 == 0  # the first frame is whole: no transparency
    assert controls[1][3] & 1 == 1 and controls[1][6] == TRANSPARENT  # the delta: unchanged pixels transparent


def test_the_transparent_index_and_mixed_sizes_are_refused(tmp_path):
    a, b = moving_square(2)
    bad = b.copy()
    bad[0, 0] = TRANSPARENT
    with pytest.raises(ValueError, match="index 255"):
        write_indexed_gif(tmp_path / "a.gif", [a, bad], PALETTE, duration_ms=100)
    with pytest.raises(ValueError, match="differ in size"):
        write_indexed_gif(tmp_path / "a.gif", [a, b[:-1]], PALETTE, duration_ms=100)
    with pytest.raises(ValueError, match="at least one frame"):
        write_indexed_gif(tmp_path / "a.gif", [], PALETTE, duration_ms=100)
