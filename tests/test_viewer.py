"""The interactive HTML viewer (report/viewer.py): self-contained, its frames are the plan's, and in a
real headless Chromium it renders the robot and its slider moves it."""

from __future__ import annotations

import io
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from omniwmr_opt.plan import plan_from_csv
from omniwmr_opt.problem import load_problem
from omniwmr_opt.report.viewer import DEFAULT_MAX_FRAMES, MOVING_TRACES, viewer_scene, write_viewer

ROOT = Path(__file__).resolve().parents[1]
CASE = "case2_zigzag_offset"
PLANNERS = ("baseline", "optimized")
CHROMIUM = Path("/usr/bin/chromium")
# How Chromium runs on these machines (closed network: no background connections) and for CI;
# Playwright adds --headless and a fresh temporary --user-data-dir. WebGL: headless Debian Chromium 150
# renders plotly's gl3d in software (ANGLE on Vulkan SwiftShader) with these flags even without the
# last one (checked); --enable-unsafe-swiftshader keeps that software WebGL should a later Chromium
# drop its automatic SwiftShader fallback for WebGL, which Chromium has announced.
CHROMIUM_FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader"]
ARM_RGB = (0xE8, 0x86, 0x0C)  # the viewer's arm colour (_COLORS["arm"])


@pytest.fixture(scope="module")
def case2():
    problem = load_problem(ROOT / "problems" / f"{CASE}.yaml")
    plans = {k: plan_from_csv(ROOT / "results" / CASE / k / "plan.csv") for k in PLANNERS}
    return problem, plans


def embedded_data(page: str) -> dict:
    """The viewer's per-frame JSON, read back out of the page."""
    m = re.search(r'<script type="application/json" id="viewer-data">(.*?)</script>', page, re.S)
    assert m, "no embedded viewer data"
    return json.loads(m.group(1))


class _Resources(HTMLParser):
    """Every URL a page's tags point to (src, href), and the text of its <script> and <style>."""

    def __init__(self):
        super().__init__()
        self.urls, self.scripts, self.styles, self._in = [], [], [], None

    def handle_starttag(self, tag, attrs):
        self.urls += [(tag, k, v or "") for k, v in attrs if k in ("src", "href", "srcset", "data", "poster")]
        self._in = tag if tag in ("script", "style") else None
        if tag == "script":
            self.scripts.append([dict(attrs), ""])

    def handle_endtag(self, tag):
        self._in = None

    def handle_data(self, data):
        if self._in == "script":
            self.scripts[-1][1] += data
        elif self._in == "style":
            self.styles.append(data)


def test_viewer_is_self_contained_and_its_frames_are_the_plans(case2, tmp_path):
    problem, plans = case2
    scenes = {k: viewer_scene(plans[k], problem.model, problem) for k in PLANNERS}
    path = write_viewer(scenes, tmp_path / "plan.html", title=CASE)
    page = path.read_text(encoding="utf-8")

    res = _Resources()
    res.feed(page)
    # Nothing to fetch: no script, stylesheet, image or font from anywhere; the only URL is the empty
    # data: icon (which stops Chromium asking for favicon.ico).
    assert all(v.startswith("data:") for _, _, v in res.urls), res.urls
    assert not any("src" in attrs for attrs, _ in res.scripts)
    assert not any(re.search(r"@import|url\(", css) for css in res.styles)
    assert any("plotly.js v" in text[:200] and len(text) > 3_000_000 for _, text in res.scripts), "plotly.js not inlined"

    data = embedded_data(page)
    assert [p["name"] for p in data["plots"]] == list(PLANNERS)
    limits_j, limits_w = problem.limits.joint_torque, problem.limits.wheel_torque
    for p in data["plots"]:
        plan = plans[p["name"]]
        idx = np.array(p["index"])
        # Frames spread over the whole plan, start and end included, in time order.
        assert 2 <= len(idx) <= DEFAULT_MAX_FRAMES
        assert idx[0] == 0 and idx[-1] == len(plan.t) - 1 and np.all(np.diff(idx) > 0)
        assert np.diff(plan.t[idx]).max() < 3 * plan.duration / DEFAULT_MAX_FRAMES
        np.testing.assert_allclose(p["t"], plan.t[idx], atol=1e-5)
        # The arm's last point is the torch tip of the plan table (ee_x, ee_y, ee_z) at the frame's
        # sample: positions rounded to 10 µm in the page.
        arm = np.array(p["arm"])
        assert arm.shape == (len(idx), 7, 3)
        np.testing.assert_allclose(arm[:, -1], plan.ee[idx], atol=1e-5)
        # The deck is centred on the platform pose of the same sample, at deck height.
        deck = np.array(p["deck"])
        np.testing.assert_allclose(deck.mean(1)[:, :2], plan.q[idx, :2], atol=1e-5)
        np.testing.assert_allclose(deck[..., 2], problem.model.platform.deck_height, atol=1e-5)
        # The welded part ends where the torch is (within the plan's seam error and the drawn
        # seam's chords), and is the whole seam at the end.
        end = np.array(p["weld_end"])
        assert np.linalg.norm(end - arm[:, -1], axis=1).max() < 3e-3
        assert p["weld_n"][0] == 0 and p["weld_n"][-1] >= len(p["weld_line"]) - 1
        # Peaks so far: the running maximum of the normalized torques over the plan's samples.
        run_j = np.maximum.accumulate((np.abs(plan.tau_arm) / limits_j).max(1))
        run_w = np.maximum.accumulate((np.abs(plan.tau_wheel) / limits_w).max(1))
        np.testing.assert_allclose(p["peak_joint"], run_j[idx], atol=1e-5)
        np.testing.assert_allclose(p["peak_wheel"], run_w[idx], atol=1e-5)
        # The figure shows frame 0 in the moving traces, named as the page's script expects.
        traces = p["figure"]["data"]
        names = [traces[i]["name"] for i in p["moving"]]
        assert names[:4] == ["deck", "deck & wheels", "arm", "torch tip"] and len(names) == len(MOVING_TRACES)
        tip = traces[p["moving"][3]]
        np.testing.assert_allclose([tip["x"][0], tip["y"][0], tip["z"][0]], plan.ee[0], atol=1e-5)
        scene = p["figure"]["layout"]["scene"]
        assert scene["xaxis"]["title"]["text"] == "world x [m]" and scene["zaxis"]["title"]["text"] == "world z [m]"
        # Equal scale: the aspect ratio is the ranges' proportion.
        extent = np.array([np.ptp(scene[a]["range"]) for a in ("xaxis", "yaxis", "zaxis")])
        np.testing.assert_allclose([scene["aspectratio"][a] for a in "xyz"], extent / extent.max(), rtol=1e-9)
    assert path.stat().st_size < 6e6


def test_viewer_of_a_bare_plan_table_draws_the_torch_path_as_the_weld(case2, tmp_path, model):
    _, plans = case2
    plan = plans["optimized"]
    page = write_viewer({"plan": viewer_scene(plan, model, max_frames=50)}, tmp_path / "bare.html").read_text()
    p = embedded_data(page)["plots"][0]
    assert len(p["index"]) <= 50 and p["weld_end"] is None
    assert [t["name"] for t in p["figure"]["data"]][:2] == ["platform centre (floor)", "torch path"]
    np.testing.assert_allclose(np.array(p["weld_line"])[np.array(p["weld_n"]) - 1], plan.ee[p["index"]], atol=1e-5)


# --- in a real browser ------------------------------------------------------------------------------

def _png(data: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)


def _arm_pixels(img: np.ndarray) -> np.ndarray:
    """Pixels of the arm's colour (lines are drawn unlit, so they keep it but at anti-aliased edges)."""
    return (np.abs(img - np.array(ARM_RGB)) < 40).all(-1)


def test_viewer_renders_the_robot_and_its_slider_moves_it(case2, tmp_path):
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not installed (Debian package chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright not installed")
    problem, plans = case2
    plan = plans["optimized"]
    path = write_viewer({"optimized": viewer_scene(plan, problem.model, problem)}, tmp_path / "plan.html",
                        title=f"{CASE}: optimized")

    with sync_playwright() as pw:
        # Playwright gives the browser a fresh temporary --user-data-dir and removes it afterwards.
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            requests, errors = [], []
            page.on("request", lambda r: requests.append(r.url))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(path.as_uri())
            page.wait_for_function("window.viewer && window.viewer.ready", timeout=30_000)
            assert page.evaluate("() => !!document.querySelector('#plot0 canvas')"), "no WebGL canvas"

            # Drawn to scale: the rendered aspect ratio is the axis ranges' proportion (one metre as long
            # on every axis), whatever plotly's aspect mode makes of the traces' data.
            rendered = page.evaluate("""() => { const s = window.viewer.plots[0].div._fullLayout.scene;
                return [s.aspectratio.x, s.aspectratio.y, s.aspectratio.z,
                        ...[s.xaxis, s.yaxis, s.zaxis].map(a => a.range[1] - a.range[0])]; }""")
            np.testing.assert_allclose(np.array(rendered[:3]) / rendered[0], np.array(rendered[3:]) / rendered[3], rtol=1e-6)

            plot = page.locator("#plot0")
            slider = page.locator("#time")

            def redrawn():
                # The page's update resolves after Plotly.restyle; gl3d draws on the next animation frame.
                page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
                return _png(plot.screenshot())

            def move_to(how):
                how()
                page.wait_for_function("v => window.viewer.shown === parseFloat(v)", arg=slider.input_value(),
                                       timeout=10_000)
                return redrawn()

            start = redrawn()
            page.evaluate("() => { const p = window.viewer.plots[0]; return Plotly.restyle(p.div, {visible: false}, p.moving); }")
            hidden = redrawn()
            page.evaluate("() => { const p = window.viewer.plots[0]; return Plotly.restyle(p.div, {visible: true}, p.moving); }")

            # The robot is drawn: hiding its traces changes the plot, and takes the arm's colour away.
            assert (np.abs(start - hidden).sum(-1) > 30).sum() > 2000
            assert _arm_pixels(start).sum() > 500 and _arm_pixels(hidden).sum() < 50

            # Moved the way a user does: typed into the range input, then the End key.
            middle = move_to(lambda: slider.fill(str(plan.duration / 2)))
            t_mid = float(slider.input_value())
            assert abs(t_mid - plan.duration / 2) < plan.duration / 100
            assert page.locator("#tnow").inner_text() == f"t = {t_mid:.1f} s"
            moved = _arm_pixels(start) ^ _arm_pixels(middle)
            assert moved.sum() > 300, "the arm did not move with the slider"
            end = move_to(lambda: slider.press("End"))
            assert page.locator("#tnow").inner_text() == f"t = {plan.duration:.1f} s"
            assert (_arm_pixels(middle) ^ _arm_pixels(end)).sum() > 300
            n_frames = len(embedded_data(path.read_text())["plots"][0]["t"])
            assert page.evaluate("() => window.viewer.plots[0].frame()") == n_frames - 1
            # The peak readout at the end is the plan's overall peak joint torque.
            peak = np.max(np.abs(plan.tau_arm) / problem.limits.joint_torque)
            assert f"joints {peak:.3f}" in page.locator("#peak0").inner_text()
            assert not errors, errors
            # Nothing but the file itself was loaded: the page works offline.
            assert requests == [path.as_uri()], requests
        finally:
            browser.close()
