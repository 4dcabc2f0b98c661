"""The 3-D animation draws the plan it is given, and writes clips with the frames it promises.

The drawing is checked against the plan table itself (the torch tip against ee_x, ee_y, ee_z, the
arm's mount against the platform pose and mount_x, mount_y), read back from the figure's artists
after the update FuncAnimation calls, so a drawing of the wrong sample, in the wrong frame or without
the mount offset fails.
"""

import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from omniwmr_opt.plan import plan_from_csv, read_table
from omniwmr_opt.problem import load_problem
from omniwmr_opt.report.animation import (
    animation_figure,
    animation_scenes,
    clip_speed,
    default_speed,
    write_animation,
)
from omniwmr_opt.report.scene import frame_indices

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "results" / "case2_zigzag_offset"
PLANNERS = ("baseline", "optimized")


@pytest.fixture(scope="module")
def problem():
    return load_problem(ROOT / "problems" / "case2_zigzag_offset.yaml")


@pytest.fixture(scope="module")
def tables():
    """The plan tables as plain columns, read without the Plan class."""
    return {name: read_table(CASE / name / "plan.csv") for name in PLANNERS}


@pytest.fixture(scope="module")
def plans():
    return {name: plan_from_csv(CASE / name / "plan.csv") for name in PLANNERS}


@pytest.mark.parametrize("with_problem", [True, False], ids=["problem", "bare-plan"])
def test_drawn_torch_tip_and_mount_are_the_plan_tables(problem, tables, plans, with_problem):
    fps, speed = 10.0, 5.0
    scenes = animation_scenes(plans, problem.model, problem if with_problem else None, fps=fps, speed=speed)
    drawn = animation_figure(scenes, title="test", fps=fps)
    deck_height = problem.model.platform.deck_height
    assert drawn.n_frames == max(len(frame_indices(tables[n]["t"], fps, speed)) for n in PLANNERS)
    for k in (0, 13, 37, 64, drawn.n_frames - 1):
        drawn.update(k)
        for name, table in tables.items():
            row = frame_indices(table["t"], fps, speed)[k]
            art = drawn.artists[name]
            ee = np.array([table["ee_x"][row], table["ee_y"][row], table["ee_z"][row]])
            tip = np.array(art["tip"].get_data_3d(), float).ravel()
            torch_end = np.array(art["torch"].get_data_3d(), float)[:, -1]
            np.testing.assert_allclose(tip, ee, atol=1e-9, rtol=0, err_msg=f"{name}, frame {k}")
            np.testing.assert_allclose(torch_end, ee, atol=1e-9, rtol=0, err_msg=f"{name}, frame {k}")

            # the arm's first point is the mount: platform pose (world) + mount offset (platform frame)
            x, y, yaw = table["x"][row], table["y"][row], table["yaw"][row]
            mx, my = table["mount_x"][row], table["mount_y"][row]
            mount = [x + np.cos(yaw) * mx - np.sin(yaw) * my, y + np.sin(yaw) * mx + np.cos(yaw) * my, deck_height]
            arm = np.array(art["arm"].get_data_3d(), float)
            np.testing.assert_allclose(arm[:, 0], mount, atol=1e-9, rtol=0, err_msg=f"{name}, frame {k}")
            deck = np.array(art["deck_outline"].get_data_3d(), float)[:, :4]
            np.testing.assert_allclose(deck.mean(1), [x, y, deck_height], atol=1e-9, rtol=0)
            assert f"t = {table['t'][row]:5.1f} s" in art["title"].get_text()
    # both plans have a real mount offset and move the platform, so ignoring either would show
    for table in tables.values():
        assert np.hypot(table["mount_x"][0], table["mount_y"][0]) > 0.05
        assert np.ptp(table["y"]) > 0.1


def test_default_speed_plays_case2_in_ten_seconds(problem, plans):
    assert default_speed(50.0) == 5.0
    assert default_speed(4.0) == 1.0  # never slow motion
    scenes = animation_scenes(plans, problem.model, problem, fps=10.0)
    for scene in scenes.values():
        # a 50 s plan (ending at 49.99999999999955 s) at 5x: 101 frames 0.5 s of plan apart
        assert scene.n_frames == 101
        assert (scene.n_frames - 1) / 10.0 <= 10.0 + 1e-12
        assert clip_speed(scene, 10.0) == pytest.approx(5.0, rel=0.02)


def test_gif_has_the_frames_frame_indices_gives(problem, plans, tmp_path, capsys):
    fps, speed = 2.0, 10.0
    scenes = animation_scenes({"optimized": plans["optimized"]}, problem.model, problem, fps=fps, speed=speed)
    out = write_animation(scenes, tmp_path / "clip.gif", fps=fps, progress=True)
    n = len(frame_indices(plans["optimized"].t, fps, speed))
    assert n == 11
    with Image.open(out) as gif:
        assert gif.n_frames == n
        assert gif.info["duration"] == 500
    assert f"{n}/{n}" in capsys.readouterr().err  # the progress bar ran to the end

    write_animation(scenes, tmp_path / "quiet.gif", fps=fps, progress=False)
    assert capsys.readouterr().err == ""


def test_mp4_is_written(problem, plans, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    try:
        exe = imageio_ffmpeg.get_ffmpeg_exe()
        subprocess.run([exe, "-version"], check=True, capture_output=True, timeout=30)
    except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
        pytest.skip(f"imageio-ffmpeg's binary does not run: {exc}")
    scenes = animation_scenes({"baseline": plans["baseline"]}, problem.model, problem, fps=2.0, speed=25.0)
    out = write_animation(scenes, tmp_path / "clip.mp4", fps=2.0, progress=False)
    assert out.stat().st_size > 1000


def test_unknown_suffix_raises_naming_the_allowed_ones(problem, plans, tmp_path):
    scenes = animation_scenes({"baseline": plans["baseline"]}, problem.model, problem, fps=2.0, speed=25.0)
    with pytest.raises(ValueError, match=r"\.gif.*\.mp4"):
        write_animation(scenes, tmp_path / "clip.avi", progress=False)
    assert not (tmp_path / "clip.avi").exists()


def test_blitted_frames_are_the_full_redraws(problem, plans):
    """The clip's frames are drawn by blitting the moving panels over the background rendered once; every
    frame must be, pixel for pixel, what a full redraw of the figure at that frame gives (a background
    not restored, a panel left out or a frame drawn before its update differs)."""
    from omniwmr_opt.report.animation import _render_rgba, rendered_frames

    scenes = animation_scenes(plans, problem.model, problem, fps=2.0, speed=20.0)
    blitted = [frame.copy() for frame in rendered_frames(animation_figure(scenes, title="t", fps=2.0))]
    full = animation_figure(scenes, title="t", fps=2.0)
    assert len(blitted) == full.n_frames >= 3
    for k in range(full.n_frames):
        full.update(k)
        np.testing.assert_array_equal(blitted[k], _render_rgba(full.fig))


def test_a_clip_rendered_beside_is_the_one_rendered_here(problem, plans, tmp_path, monkeypatch):
    """``pool.beside`` renders in a forked child on Linux and inline elsewhere: the same bytes either way,
    and an error in the child reaches the caller."""
    import sys

    from omniwmr_opt import pool

    scenes = animation_scenes(plans, problem.model, problem, fps=2.0, speed=20.0)
    here = write_animation(scenes, tmp_path / "here.gif", fps=2.0, progress=False)
    forked = pool.beside(write_animation, scenes, tmp_path / "forked.gif", 2.0, False)
    assert forked.result(timeout=120) == tmp_path / "forked.gif"
    monkeypatch.setattr(sys, "platform", "win32")
    inline = pool.beside(write_animation, scenes, tmp_path / "inline.gif", 2.0, False)
    assert not (tmp_path / "inline.gif").exists()  # computed when asked for
    inline.result()
    assert here.read_bytes() == (tmp_path / "forked.gif").read_bytes() == (tmp_path / "inline.gif").read_bytes()
    monkeypatch.undo()
    with pytest.raises(ValueError, match="unsupported animation format"):
        pool.beside(write_animation, scenes, tmp_path / "clip.avi", 2.0, False).result(timeout=120)
