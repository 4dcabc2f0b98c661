"""The ``animate`` and ``view`` commands and what ``solve`` writes in 3-D."""

import json
from pathlib import Path

import numpy as np
from PIL import Image

from omniwmr_opt.cli import main
from omniwmr_opt.plan import plan_from_csv
from omniwmr_opt.report.scene import frame_indices

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "case2_zigzag_offset"
PROBLEM = ROOT / "problems" / "case2_zigzag_offset.yaml"
PLANS = [RESULTS / "baseline" / "plan.csv", RESULTS / "optimized" / "plan.csv"]


def test_animate_both_plans_side_by_side(tmp_path, capsys):
    out = tmp_path / "clip.gif"
    assert main(["animate", *map(str, PLANS), "--problem", str(PROBLEM), "-o", str(out), "--fps", "2",
                 "--speed", "10", "--quiet"]) == 0
    assert "baseline, optimized" in capsys.readouterr().out
    t = plan_from_csv(PLANS[1]).t
    with Image.open(out) as gif:
        # one frame per 10 s of plan time at 2 frames per second of clip, first and last included
        assert gif.n_frames == len(frame_indices(t, 2.0, 10.0))
        assert gif.info["duration"] == 500
        assert gif.size[0] > 1.8 * gif.size[1]  # two panels side by side


def test_animate_refuses_an_unknown_format_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "clip.avi"
    assert main(["animate", str(PLANS[1]), "-o", str(out)]) == 2
    assert ".gif, .mp4" in capsys.readouterr().err
    assert not out.exists()


def test_view_writes_one_offline_file_per_call(tmp_path):
    out = tmp_path / "viewer.html"
    assert main(["view", *map(str, PLANS), "--problem", str(PROBLEM), "-o", str(out), "--max-frames", "40"]) == 0
    html = out.read_text()
    assert "<script src=" not in html
    data = json.loads(html.split('<script type="application/json" id="viewer-data">', 1)[1].split("</script>", 1)[0])
    assert [s["name"] for s in data["plots"]] == ["baseline", "optimized"]
    plan = plan_from_csv(PLANS[1])
    shown = data["plots"][1]
    assert len(shown["index"]) <= 40
    tips = np.array(shown["arm"])[:, -1]
    np.testing.assert_allclose(tips, plan.ee[shown["index"]], atol=1e-5)  # the JSON keeps 10 µm


def test_frames_of_every_plan_in_a_clip_are_at_the_same_plan_time():
    """At 1x and 10 frames/s, plans sampled every 0.1-0.3 s: frame k shows plan time 0.1 k s (within
    half a sample spacing) in both, a coarse plan holding its frame, and the last frame is the end."""
    case1 = ROOT / "results" / "case1_straight_440"
    for name in ("baseline", "optimized"):
        t = plan_from_csv(case1 / name / "plan.csv").t
        i = frame_indices(t, 10.0, 1.0)
        assert len(i) == round(t[-1] / 0.1) + 1
        spacing = np.max(np.diff(t))
        assert np.all(np.abs(t[i] - np.minimum(0.1 * np.arange(len(i)), t[-1])) <= spacing / 2 + 1e-9)
        assert i[-1] == len(t) - 1
