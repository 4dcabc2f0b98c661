"""The NLP's hand-assembled derivatives and its on-disk cache."""

import numpy as np
import casadi as ca
import pytest

from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.planners.multistart import seams_first_start
from omniwmr_opt.planners.nlp import build_nlp
from omniwmr_opt.planners.optimizer import initial_guess, solve_nlp
from omniwmr_opt.planners.solving import start_transit_scales
from omniwmr_opt.problem import load_job, load_problem, problem_from_dict

from .conftest import PROBLEMS, problem_data


@pytest.fixture(scope="module")
def small():
    problem = load_problem(PROBLEMS / "case2_zigzag_offset.yaml")
    nlp = build_nlp(problem, n_intervals=12, cache=False)
    return problem, nlp


@pytest.fixture(scope="module")
def small_job(tmp_path_factory):
    """A two-seam job on coarse grids, its NLP, a start and that start's transit scales."""
    from .test_job_optimizer import SHORT_STIFFENER

    path = tmp_path_factory.mktemp("job") / "short_stiffener.yaml"
    path.write_text(SHORT_STIFFENER.replace("nodes: 20", "nodes: 10").replace("nodes: 12", "nodes: 8"))
    job = load_job(path)
    nlp = build_nlp(job, cache=False)
    start, _ = seams_first_start(job, progress=False)
    return job, nlp, start


def _random_parameters(nlp, x0, rng, scales=()):
    edges = nlp.keepout_edges(x0)
    edges[:, len(edges[0]) // 2:] = np.array([[-1.0], [0.0], [-0.3]])  # a side switch half way: both edge rows live
    return nlp.parameters((0.7, 1.3), edges, 0.02, smoothness=rng.uniform(0.5, 2.0, nlp.n_seams), time_weight=0.3,
                          transit_scales=scales)


@pytest.mark.parametrize("case", ["single seam", "job"])
def test_assembled_jacobian_and_hessian_equal_casadis_own(case, small, small_job, rng):
    """The block-assembled Jacobian and Lagrangian Hessian are CasADi's AD of the same oracle, entry by
    entry, at a random point with random multipliers and per-point parameters (a scatter into the wrong
    row, a dropped shared variable, a per-point parameter read from the wrong point or a missed objective
    term would show); for a single seam and for a job (transit defects, free durations)."""
    if case == "single seam":
        problem, nlp = small
        x0 = initial_guess(nlp, baseline_plan(problem))
        p = _random_parameters(nlp, x0, rng)
    else:
        _, nlp, start = small_job
        scales = start_transit_scales(nlp, start)
        x0 = initial_guess(nlp, start, on_seam=True)
        p = _random_parameters(nlp, x0, rng, scales * 1.3)
    f = nlp.functions
    x_sym, p_sym = ca.SX.sym("x", nlp.n_x), ca.SX.sym("p", len(p))
    obj, g = f["nlp"].expand()(x_sym, p_sym)
    lam_f, lam_g = ca.SX.sym("lf"), ca.SX.sym("lg", g.shape[0])
    ref_jac = ca.Function("rj", [x_sym, p_sym], [ca.jacobian(g, x_sym)])
    ref_hess = ca.Function("rh", [x_sym, p_sym, lam_f, lam_g],
                           [ca.triu(ca.hessian(lam_f * obj + ca.dot(lam_g, g), x_sym)[0])])
    x = x0 + 1e-2 * rng.normal(size=nlp.n_x) * np.maximum(np.abs(x0), 1e-2)
    lf, lg = 0.9, rng.normal(size=g.shape[0])
    jac = np.asarray(ca.densify(f["jac_g"](x, p)[1]))
    np.testing.assert_allclose(jac, np.asarray(ca.densify(ref_jac(x, p))), rtol=1e-9, atol=1e-9)
    hess = np.asarray(ca.densify(f["hess_lag"](x, p, lf, lg)))
    ref = np.asarray(ca.densify(ref_hess(x, p, lf, lg)))
    assert np.abs(ref).max() > 1.0  # the check sees real curvature
    np.testing.assert_allclose(hess, ref, rtol=1e-8, atol=1e-8 * np.abs(ref).max())
    # the objective's own curvature is orders of magnitude below the constraints': compare it alone
    hess_f = np.asarray(ca.densify(f["hess_lag"](x, p, 1.0, np.zeros_like(lg))))
    ref_f = np.asarray(ca.densify(ref_hess(x, p, 1.0, np.zeros_like(lg))))
    assert np.abs(ref_f).max() > 0
    np.testing.assert_allclose(hess_f, ref_f, rtol=1e-10, atol=1e-12 * np.abs(ref_f).max())
    grad = np.asarray(f["grad_f"](x, p)[1]).ravel()
    np.testing.assert_allclose(grad, np.asarray(ca.Function("rg", [x_sym, p_sym], [ca.gradient(obj, x_sym)])(x, p)).ravel(),
                               rtol=1e-10, atol=1e-12)


def test_cache_reuses_a_structure_and_rebuilds_a_new_one(tmp_path, monkeypatch):
    """Second build of the same problem, and of one with other limits and mount: loaded (hit) and
    numerically the same functions; another grid or another seam: built anew (miss)."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    problem = load_problem(PROBLEMS / "case2_zigzag_offset.yaml")
    first = build_nlp(problem, n_intervals=12)
    second = build_nlp(problem, n_intervals=12)
    changed = problem_from_dict(problem_data("case2_zigzag_offset", {"limits.keepout_clearance": 0.05,
                                                                     "mount.offset": [0.0, 0.05]}))
    third = build_nlp(changed, n_intervals=12)
    assert (first.cache, second.cache, third.cache) == ("miss", "hit", "hit")
    assert not np.array_equal(third.lbg, first.lbg)  # the bounds are the new problem's own
    other_grid = build_nlp(problem, n_intervals=14)
    seam = problem_from_dict(problem_data("case2_zigzag_offset", {"seam.points": [[0.34, -0.25], [0.42, 0.0]]}))
    other_seam = build_nlp(seam, n_intervals=12)
    assert (other_grid.cache, other_seam.cache) == ("miss", "miss")
    x = np.linspace(-1, 1, first.n_x)
    p = first.parameters((1.0, 1.0), (-1.0, 0.0, -0.325))
    for name in ("jac_g", "hess_lag"):
        args = (x, p) if name == "jac_g" else (x, p, 1.0, np.ones(len(first.lbg)))
        a, b = first.functions[name].call(list(args)), second.functions[name].call(list(args))
        np.testing.assert_array_equal(np.asarray(ca.densify(a[-1])), np.asarray(ca.densify(b[-1])))
    assert len(list(tmp_path.iterdir())) == 3



def test_problems_alike_in_shape_never_share_a_cache_entry(tmp_path, monkeypatch):
    """Two seams alike in every shape (the same points, the same grid, the same number of every kind of
    constraint) but 1 mm apart, one point moved or the whole seam higher: each gets its own entry, and
    the functions the cache hands back are the problem's own (a constraint evaluation equal to an
    uncached build's), so a key that hashed only the arrays' shapes would show here."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    points = [[0.34, -0.253772], [0.42, -0.126886], [0.34, 0.0], [0.42, 0.126886], [0.34, 0.253772]]
    moved = [list(p) for p in points]
    moved[2][0] += 0.001  # point C, 1 mm toward the plate's middle
    variants = {"as given": problem_from_dict(problem_data("case2_zigzag_offset", {})),
                "one point moved 1 mm": problem_from_dict(problem_data("case2_zigzag_offset", {"seam.points": moved})),
                "1 mm higher": problem_from_dict(problem_data("case2_zigzag_offset", {"workpiece.height": 0.321}))}
    built = {name: build_nlp(problem, n_intervals=8) for name, problem in variants.items()}
    assert {name: nlp.cache for name, nlp in built.items()} == dict.fromkeys(variants, "miss")
    assert len({nlp.n_x for nlp in built.values()}) == 1 and len({len(nlp.lbg) for nlp in built.values()}) == 1
    assert len(list(tmp_path.iterdir())) == 3
    x = initial_guess(built["as given"], baseline_plan(variants["as given"]))
    keepout = np.r_[built["as given"].keepout_edges(x)[:2, 0], -0.325]
    g = {name: nlp.constraints(x, keepout) for name, nlp in built.items()}
    for name, problem in variants.items():
        again = build_nlp(problem, n_intervals=8)  # from the cache now
        assert again.cache == "hit"
        np.testing.assert_allclose(again.constraints(x, keepout), build_nlp(problem, n_intervals=8, cache=False)
                                   .constraints(x, keepout), rtol=1e-12, atol=1e-12, err_msg=name)
        if name != "as given":
            assert np.abs(g[name] - g["as given"]).max() > 1e-3, name  # the 1 mm shows in the seam-error rows

def test_solution_reports_build_facts(small):
    problem, nlp = small
    sol = solve_nlp(nlp, initial_guess(nlp, baseline_plan(problem)), progress=False)
    facts = sol.info()["solver"]
    assert facts["cache"] == "off" and 0 < facts["build_time_s"] < 60


DETERMINISM_SCRIPT = r"""
import json, sys
import numpy as np
from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.planners.optimizer import build_nlp, initial_guess, solve_nlp
from omniwmr_opt.problem import load_problem
problem = load_problem(sys.argv[1])
nlp = build_nlp(problem)
x0 = initial_guess(nlp, baseline_plan(problem))
x0 = x0 * (1.0 + float(sys.argv[2]) * np.cos(np.arange(len(x0))))  # a last-digit difference in the start
sol = solve_nlp(nlp, x0, progress=False)
lim = problem.limits
print(json.dumps({"status": sol.status, "iterations": sol.iterations,
                  "tau_arm": (sol.plan.tau_arm / lim.joint_torque).tolist(),
                  "tau_wheel": (sol.plan.tau_wheel / lim.wheel_torque).tolist()}))
"""


def test_same_plan_from_a_perturbed_start_and_other_thread_settings(tmp_path):
    """Determinism we promise: the quick start's problem solved in two processes, one with a start
    differing in the last digits (1e-13 relative, what another machine's baseline gives) and other BLAS /
    OpenMP thread settings, gives torques that agree within 0.5 % of each limit at every sample of the
    fine verification grid (before the smoothness weight was raised, such a difference moved wheel
    peaks by 4-14 %)."""
    import json
    import os
    import subprocess
    import sys

    problem = PROBLEMS / "case2_zigzag_offset.yaml"
    runs = []
    for perturbation, threads in ((0.0, "1"), (1e-13, "2")):
        env = {**os.environ, "OMP_NUM_THREADS": threads, "OPENBLAS_NUM_THREADS": threads,
               "OMNIWMR_OPT_CACHE": str(tmp_path)}
        out = subprocess.run([sys.executable, "-c", DETERMINISM_SCRIPT, str(problem), repr(perturbation)], env=env,
                             check=True, capture_output=True, text=True).stdout
        runs.append(json.loads(out.splitlines()[-1]))
    a, b = runs
    assert a["status"] == b["status"] == "Solve_Succeeded"
    for key in ("tau_arm", "tau_wheel"):
        assert np.abs(np.array(a[key]) - np.array(b[key])).max() < 0.005


def test_cache_command_reports_and_clears(tmp_path, monkeypatch, capsys):
    from omniwmr_opt.cli import main

    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "nlp"))
    build_nlp(load_problem(PROBLEMS / "case2_zigzag_offset.yaml"), n_intervals=12)
    assert main(["cache"]) == 0
    assert "1 problem structure(s)" in capsys.readouterr().out
    assert main(["cache", "clear"]) == 0
    assert not (tmp_path / "nlp").exists()
    rebuilt = build_nlp(load_problem(PROBLEMS / "case2_zigzag_offset.yaml"), n_intervals=12)
    assert rebuilt.cache == "miss"


def test_every_point_keeps_out_of_its_own_edge_and_the_next(small_job, rng):
    """The keep-out rows of a job's NLP at a primal point, with a random workpiece edge per point (an NLP
    parameter): at every point the footprint's four corners against that point's edge and, where the next
    point's edge differs, against that one too (else a row that always holds), as computed directly from
    the poses. A per-point parameter read from another point, or the next edge taken from the wrong
    neighbour, would show."""
    from omniwmr_opt.paths.keepout import platform_corners, workpiece_edges
    from omniwmr_opt.planners.phases import NO_EDGE

    job, nlp, start = small_job
    scales = start_transit_scales(nlp, start)
    x0 = initial_guess(nlp, start, on_seam=True)
    sides = workpiece_edges(job.workpiece)
    pick = rng.integers(0, len(sides), nlp.n_points)
    pick[5:9] = pick[4]  # some neighbours alike, so both kinds of row are checked
    edges = np.array([[sides[k].normal[0], sides[k].normal[1], sides[k].offset] for k in pick]).T
    g = nlp.constraints(x0, edges, scales)
    block = next(b for b in nlp.blocks if b.name == "platform keep-out")
    rows = g[block.start:block.start + block.size].reshape(nlp.n_points, 8)
    q = nlp.unpack(x0, scales)["q"]
    corners = platform_corners(q[:3].T, job.model.platform.footprint)  # (P, 4, 2)
    nxt = np.append(pick[1:], pick[-1])
    for k in range(nlp.n_points):
        own = corners[k] @ edges[:2, k] - edges[2, k]
        np.testing.assert_allclose(rows[k, :4], own, rtol=1e-12, atol=1e-12)
        other = edges[:, k + 1] if k + 1 < nlp.n_points and nxt[k] != pick[k] else np.array(NO_EDGE)
        np.testing.assert_allclose(rows[k, 4:], corners[k] @ other[:2] - other[2], rtol=1e-12, atol=1e-12)


def test_transit_scales_change_how_rates_are_stored_not_the_motion(small_job):
    """T_ref of a transit (an NLP parameter) is only the scale its velocities and accelerations are stored
    in: the same physical motion packed with other transit scales gives the same torques, wheel speeds,
    loads and tip rows at every point, and the bounds scaled with it hold the same physical limits. A point
    taking another point's scale would change its torques."""
    _, nlp, start = small_job
    scales = start_transit_scales(nlp, start)
    x = initial_guess(nlp, start, on_seam=True)
    physical = nlp.unpack(x, scales)
    other = scales * np.array([1.7, 0.6])[:len(scales)]
    y = nlp.pack(physical, other)
    edges = nlp.keepout_edges(x)
    g_x, g_y = nlp.constraints(x, edges, scales), nlp.constraints(y, edges, other)
    for name in ("joint torque", "wheel torque", "wheel speed", "wheel normal load", "torch tip off its path"):
        b = next(b for b in nlp.blocks if b.name == name)
        np.testing.assert_allclose(g_y[b.start:b.start + b.size], g_x[b.start:b.start + b.size], rtol=1e-9, atol=1e-9,
                                   err_msg=name)
    lbx_x, ubx_x, _, _ = nlp.bounds(scales)
    lbx_y, ubx_y, _, _ = nlp.bounds(other)
    v = nlp.layout["v"][0]
    assert not np.allclose(ubx_x[v], ubx_y[v])  # stored in another scale...
    ok = np.isfinite(ubx_x[v]) & (ubx_x[v] != 0) & (x[v] != 0)
    np.testing.assert_allclose(ubx_x[v][ok] / x[v][ok], ubx_y[v][ok] / y[v][ok], rtol=1e-9)


def test_a_job_nlp_is_cached_once_per_structure(small_job, tmp_path, monkeypatch):
    """A job's NLP, built once per structure: the second build loads it (``cache: hit``), and the starts'
    choices (keep-out sides, transit durations) are parameters, so they need no rebuild."""
    job, _, _ = small_job
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    first, second = build_nlp(job), build_nlp(job)
    assert (first.cache, second.cache) == ("miss", "hit")
    x = np.linspace(-1, 1, first.n_x)
    p = first.parameters(transit_scales=np.ones(first.n_transits))
    np.testing.assert_array_equal(np.asarray(first.functions["nlp"](x, p)[1]), np.asarray(second.functions["nlp"](x, p)[1]))
