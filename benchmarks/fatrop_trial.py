"""fatrop against IPOPT + MUMPS on the collocation NLP of a single seam, restated in stage order (issue 25).

    python benchmarks/fatrop_trial.py [--problem problems/case2_zigzag_offset.yaml] [--nodes 60 100] [--repeat 2]

The production NLP (:mod:`omniwmr_opt.planners.nlp`) holds q, v, a at every Hermite–Simpson point and
shares the mount and the peak variables among all points. Here the same NLP is restated as an optimal
control problem in stage order, which fatrop needs: stage k of N holds the state
x_k = (mount, p_joint, p_wheel, P, q, v, a at node k) and the control u_k = (q, v, a at the midpoint of
interval k, a at node k + 1); the carried variables (mount, peaks) get the dynamics c_{k+1} = c_k, and
the Hermite–Simpson defects are solved for node k + 1 (x_{k+1} - F(x_k, u_k) = 0, F affine), the
midpoint ones staying as equality rows of stage k. Every row at a point (tip, torque epigraph, wheel
speed, normal load, keep-out, torch angle) is the production row, from the same point functions, and
its bounds are the production bounds. The objective is the production one read at stage 0's copy of
the carried variables. The two NLPs therefore have the same feasible set and optimum; the trial checks
that (the optimum of each mapped back to the production variables and evaluated there).

Five solves per N, each with the production tolerance, its derivative functions on CasADi's VM and one
thread for the linear algebra (``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` = 1 unless set: MUMPS would
otherwise take a second core on the wider band of the stage NLP, and CPU times would not compare): IPOPT on
the production NLP and on the stage-ordered one (what the restatement alone changes: its size and its rows'
scaling, the v rows being T times the production ones), both from the start the benchmarks use (the baseline,
re-solved onto the seam by IK); fatrop on the stage NLP from that start and from IPOPT's optimum, with the
objective scaled by N/60 above 60 intervals as IPOPT's is (decision 0003), and for its first 10 iterations
(its cost per iteration where it does not converge). Printed: iterations, status, CPU time of the solve and
of its function evaluations (the rest is the solver's own linear algebra and bookkeeping), and the objective
mapped back to the production NLP. ``--repeat``: the fastest of that many rounds.
Written to ``benchmarks/results/`` (:mod:`record`) unless ``--no-record``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import tempfile
import time
import traceback
from multiprocessing.connection import wait
from pathlib import Path

for _threads in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):  # before CasADi loads its BLAS (module doc)
    os.environ.setdefault(_threads, "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write_record  # noqa: E402
from revision import ROOT  # noqa: E402

os.environ.setdefault("OMNIWMR_OPT_COMPILE", "off")  # every solver on the VM: the comparison is of the solvers

from omniwmr_opt.planners import baseline_plan  # noqa: E402
from omniwmr_opt.planners import nlp as nlpmod  # noqa: E402
from omniwmr_opt.planners.phases import N_POINT_PARAMETERS, owners, point_data  # noqa: E402
from omniwmr_opt.planners.solving import initial_guess, solve_nlp  # noqa: E402
from omniwmr_opt.planners.structured import PlacedBlock, PointBlock, nlp_derivatives  # noqa: E402
from omniwmr_opt.problem import load_problem  # noqa: E402

N_SHARED_PEAKS = 2  # P_J, P_W


class StageNLP:
    """The production NLP ``nlp`` (one Hermite–Simpson weld phase) restated in stage order (module doc)."""

    def __init__(self, nlp):
        job = nlp.job
        if len(nlp.phases) != 1 or nlp.method.name != "hermite_simpson":
            raise ValueError("the trial restates a single seam transcribed by Hermite–Simpson")
        phase = nlp.phases[0]
        n = job.model.arm.n_joints
        self.n_q = n_q = 3 + n
        self.n_c = n_c = 2 + n + 4 + N_SHARED_PEAKS  # mount, p_joint, p_wheel, P
        self.nx, self.nu = n_c + 3 * n_q, 4 * n_q
        self.N = N = len(phase.nodes) - 1
        n_pts = 2 * N + 1
        self.n_z = N * (self.nx + self.nu) + self.nx
        lay = nlpmod._Layout(job, nlp.phases, nlp.method, nlp.layout, nlp.n_x,
                             point_data(job, list(nlp.phases), nlp.method), owners(list(nlp.phases)), ())
        layout = nlp.layout

        def x0_of(k):  # first z index of stage k's state
            return k * (self.nx + self.nu)

        def u0_of(k):
            return x0_of(k) + self.nx

        # dup[i]: the production variable z[i] stands for (its bounds and start); sel[j]: the z entry that
        # production variable j is read from (the carried ones from stage 0)
        dup = np.full(self.n_z, -1)
        sel = np.full(nlp.n_x, -1)
        carried = np.concatenate([np.arange(*layout[name][0].indices(nlp.n_x)[:2])
                                  for name in ("mount", "p_joint", "p_wheel", "P")])
        q_of = lambda name, i: layout[name][0].start + n_q * i + np.arange(n_q)  # noqa: E731
        for k in range(N + 1):
            xs = x0_of(k)
            dup[xs:xs + n_c] = carried
            # node k's q, v, a in the state; the midpoint's in the control, with a at the next node
            places = [(2 * k, xs + n_c)] + ([(2 * k + 1, u0_of(k))] if k < N else [])
            for point, first in places:
                for b, name in enumerate(("q", "v", "a")):
                    entries = first + b * n_q + np.arange(n_q)
                    dup[entries], sel[q_of(name, point)] = q_of(name, point), entries
            if k < N:
                dup[u0_of(k) + 3 * n_q:u0_of(k) + 4 * n_q] = q_of("a", 2 * k + 2)
        sel[carried] = np.arange(n_c)
        assert (dup >= 0).all() and (sel >= 0).all()
        # bounds only on the entry each production variable is read from: a copy bounded again would repeat
        # a constraint the stage dynamics already imply (a fixed mount's equality at every stage, the rest
        # at the last node on a_{N-1}'s copy too), and a solver sees linearly dependent rows
        self.bounded = np.zeros(self.n_z, bool)
        self.bounded[sel] = True
        self.dup, self.sel = dup, sel

        z = ca.MX.sym("z", self.n_z)
        p = ca.MX.sym("p", nlp.functions["nlp"].size1_in(1))
        x = z[sel.tolist()]

        def var(name):
            s, shape = layout[name]
            return ca.reshape(x[s], *shape) if len(shape) == 2 else x[s]

        terms = nlpmod.objective_terms(lay, var("q"), var("a"), var("r"), var("p_joint"), var("p_wheel"), var("P"), p)
        f = sum(terms.values())

        # the point functions with the carried variables first, so that a point's local order is z's
        fns = nlpmod._point_functions(job, nlpmod.N_WEIGHTS + 1, False)
        main = fns["main"]
        y2 = ca.SX.sym("y", main.size1_in(0))
        c_s, p_s = ca.SX.sym("c", main.size1_in(1)), ca.SX.sym("p", main.size1_in(2))
        main2 = ca.Function("main", [y2, c_s, p_s], main(ca.vertcat(y2[n_c - N_SHARED_PEAKS:], y2[:n_c - N_SHARED_PEAKS]),
                                                         c_s, p_s), ["y", "c", "p"], list(main.name_out()))
        angle = fns["angle"]
        ya = ca.SX.sym("y", angle.size1_in(0))
        ca_s, pa_s = ca.SX.sym("c", angle.size1_in(1)), ca.SX.sym("p", angle.size1_in(2))
        angle2 = ca.Function("angle", [ya, ca_s, pa_s], [angle(ca.vertcat(ya[2:], ya[:2]), ca_s, pa_s)],
                             ["y", "c", "p"], list(angle.name_out()))

        def point_vars(i):  # z indices of (mount, p_joint, p_wheel) then q, v, a at point i
            k = i // 2
            base = x0_of(k) + n_c if i % 2 == 0 else u0_of(k)
            return np.concatenate([x0_of(k) + np.arange(n_c - N_SHARED_PEAKS), base + np.arange(3 * n_q)])

        every = np.arange(n_pts)
        n_global = nlpmod.N_WEIGHTS + 1
        point_params = n_global + N_POINT_PARAMETERS * every[None, :] + np.arange(N_POINT_PARAMETERS)[:, None]
        main_block = PointBlock(main2, np.array([point_vars(i) for i in every]).T, lay.data.tip, point_params)
        angle_pts = lay.data.angle_points
        angle_block = None
        if len(angle_pts):
            idx = np.array([np.concatenate([point_vars(i)[:2], point_vars(i)[n_c - N_SHARED_PEAKS:][:n_q]])
                            for i in angle_pts]).T
            angle_block = PointBlock(angle2, idx, lay.data.angle_directions)

        # production rows of each point function's outputs at each point (for their bounds)
        out_rows = {}
        prod_spec = nlpmod._constraint_blocks(lay)
        for b in prod_spec:
            src = b["source"]
            if src[0] in ("main", "angle"):
                for j, i in enumerate(b["points"]):
                    rows = b["start"] + b["per_point"] * j + np.arange(b["per_point"])
                    out_rows.setdefault((src[0], int(i)), {})[src[1]] = rows
        peak_rows = np.concatenate([b["start"] + np.arange(b["size"]) for b in prod_spec
                                    if b["source"][:2] == ("affine", "peak")])

        # the stage-ordered rows
        T = phase.scale
        h_all = np.diff(phase.nodes)
        affine_expr, affine_index = [], []  # expressions and their rows
        lb, ub, prod_of_row = [], [], []  # bounds, and the production row (or -1: a gap or defect row, = 0)
        main_rows = np.zeros((sum(main.size1_out(i) for i in range(main.n_out())), n_pts), int)
        angle_rows = np.zeros((2, len(angle_pts)), int) if angle_block else None
        angle_col = {int(i): j for j, i in enumerate(angle_pts)}
        ng, row = [], 0

        def add_affine(expr, prod=None):
            nonlocal row
            m = expr.shape[0]
            affine_expr.append(expr)
            affine_index.append(np.arange(row, row + m))
            if prod is None:
                lb.append(np.zeros(m)), ub.append(np.zeros(m)), prod_of_row.append(np.full(m, -1))
            else:
                lb.append(nlp.lbg[prod]), ub.append(nlp.ubg[prod]), prod_of_row.append(prod)
            row += m

        def add_point(i):
            nonlocal row
            rows = np.concatenate([out_rows[("main", i)][name] for name in main.name_out()])
            main_rows[:, i] = row + np.arange(len(rows))
            lb.append(nlp.lbg[rows]), ub.append(nlp.ubg[rows]), prod_of_row.append(rows)
            row += len(rows)
            if angle_block is not None and i in angle_col:
                rows = out_rows[("angle", i)]["angle"]
                angle_rows[:, angle_col[i]] = row + np.arange(len(rows))
                lb.append(nlp.lbg[rows]), ub.append(nlp.ubg[rows]), prod_of_row.append(rows)
                row += len(rows)

        for k in range(N + 1):
            start_row = row
            xs = x0_of(k)
            cq, qk, vk, ak = (z[xs + o:xs + o + m] for o, m in ((0, n_c), (n_c, n_q), (n_c + n_q, n_q), (n_c + 2 * n_q, n_q)))
            if k < N:
                us, xn = u0_of(k), x0_of(k + 1)
                qm, vm, am, an = (z[us + b * n_q:us + (b + 1) * n_q] for b in range(4))
                cn, qn, vn, a_n = (z[xn + o:xn + o + m]
                                   for o, m in ((0, n_c), (n_c, n_q), (n_c + n_q, n_q), (n_c + 2 * n_q, n_q)))
                h = float(h_all[k])
                vs0, vsm, as0, asm, asn = vk / T, vm / T, ak / T**2, am / T**2, an / T**2
                v_next = vs0 + h / 6 * (as0 + 4 * asm + asn)  # Simpson on v̇ = a
                q_next = qk + h / 6 * (vs0 + 4 * vsm + v_next)  # Simpson on q̇ = v
                add_affine(ca.vertcat(cn - cq, qn - q_next, vn - T * v_next, a_n - an))  # x_{k+1} - F(x_k, u_k)
                gap = row - start_row
                add_affine(ca.vertcat(qm - (qk + q_next) / 2 - h / 8 * (vs0 - v_next),
                                      vsm - (vs0 + v_next) / 2 - h / 8 * (as0 - asn)))  # the midpoint's Hermite values
            else:
                gap = 0
            if k == 0:
                pj, pw, P = cq[2:2 + n], cq[2 + n:6 + n], cq[6 + n:8 + n]
                add_affine(ca.vertcat(P[0] - pj, P[1] - pw), prod=peak_rows)
            add_point(2 * k)
            if k < N:
                add_point(2 * k + 1)
            ng.append(row - start_row - gap)
        self.n_g = row
        self.lbg, self.ubg = np.concatenate(lb), np.concatenate(ub)
        self.prod_of_row = np.concatenate(prod_of_row)
        self.ng = ng

        affine_rows = np.concatenate(affine_index)
        placed = [PlacedBlock(main_block, main_rows)]
        blocks = [main_block]
        if angle_block is not None:
            placed.append(PlacedBlock(angle_block, angle_rows))
            blocks.append(angle_block)
        # g in row order: the affine rows, then every block's outputs (rows, points), permuted into place
        parts = [ca.vertcat(*affine_expr)]
        where = [affine_rows]
        for pb in placed:
            parts.append(ca.vec(ca.vertcat(*pb.block.outputs(z, p))))
            where.append(pb.rows.ravel(order="F"))
        where = np.concatenate(where)
        assert np.array_equal(np.sort(where), np.arange(self.n_g))
        order = np.empty(self.n_g, int)
        order[where] = np.arange(self.n_g)
        g = ca.vertcat(*parts)[order.tolist()]
        self.functions = nlp_derivatives(z, p, f, g, affine_rows, placed)

    def bounds(self, lbx: np.ndarray, ubx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The stage variables' bounds from the production ones (copies unbounded)."""
        return (np.where(self.bounded, lbx[self.dup], -np.inf), np.where(self.bounded, ubx[self.dup], np.inf))

    def lift(self, x: np.ndarray) -> np.ndarray:
        """A production primal point in the stage variables."""
        return np.asarray(x, float)[self.dup]

    def lower(self, z: np.ndarray) -> np.ndarray:
        """A stage primal point in the production variables."""
        return np.asarray(z, float)[self.sel]


FATROP_ITERATIONS = 300  # fatrop's budget: IPOPT needs 20-45 iterations on these NLPs
FATROP_TIMED = 10  # iterations of the run that only times fatrop's iterations
FATROP_SECONDS = 120.0  # a fatrop solve is stopped after this (its restoration phase can run on without printing)


def _fatrop_solve(solver, z0, p, lbz, ubz, stage):
    t0 = time.perf_counter()
    out = solver(x0=z0, p=p, lbx=lbz, ubx=ubz, lbg=stage.lbg, ubg=stage.ubg)
    stats = solver.stats()
    keep = {k: v for k, v in stats.items() if k in ("iter_count", "return_status", "t_proc_total", "fatrop")
            or k.startswith("t_proc_nlp_")}
    return keep, np.asarray(out["x"]).ravel(), time.perf_counter() - t0


def in_child(task, seconds: float):
    """``task()`` in a forked process: ("done", its result), ("error", the traceback), ("died", exit code)
    or ("timeout", None) when it has not answered within ``seconds``."""
    ctx = mp.get_context("fork")
    reader, writer = ctx.Pipe(duplex=False)

    def run():
        try:
            writer.send(("done", task()))
        except BaseException:
            writer.send(("error", traceback.format_exc()))

    child = ctx.Process(target=run, daemon=True)
    child.start()
    writer.close()
    try:
        ready = wait([reader, child.sentinel], timeout=seconds)
        if reader in ready:
            try:
                return reader.recv()
            except EOFError:
                pass
        if not ready:
            return ("timeout", None)
        child.join(1.0)
        return ("died", child.exitcode)
    finally:
        child.kill()
        child.join()


def cpu_stats(stats: dict) -> tuple[float, float]:
    """(CPU of the solve, CPU of its function evaluations) in s, from nlpsol's stats."""
    functions = sum(v for k, v in stats.items() if k.startswith("t_proc_nlp_") or k.startswith("t_proc_callback"))
    return float(stats["t_proc_total"]), float(functions)


def measure(problem_path: Path, n: int) -> list[dict]:
    problem = load_problem(problem_path)
    nlp = nlpmod.build_nlp(problem, n_intervals=n, cache=False)
    base = baseline_plan(problem)
    x0 = initial_guess(nlp, base)
    ref = solve_nlp(nlp, x0, progress=False, max_iter=0)  # only for the parameters the pipeline would pass
    p = ref.parameters()
    lbx, ubx, lbg, ubg = nlp.bounds(())
    x0 = np.clip(x0, lbx, ubx)
    opts = problem.solver
    ipopt = nlpmod.ipopt_options(opts, opts.max_iter, False, False)
    if n > nlpmod.REFERENCE_INTERVALS:  # as CollocationNLP.solver does
        ipopt["obj_scaling_factor"] = n / nlpmod.REFERENCE_INTERVALS
    rows = []

    t0 = time.perf_counter()
    solver = ca.nlpsol("production", "ipopt", nlp.functions["nlp"],
                       {"grad_f": nlp.functions["grad_f"], "jac_g": nlp.functions["jac_g"],
                        "hess_lag": nlp.functions["hess_lag"], "print_time": False, "record_time": True, "ipopt": ipopt})
    out = solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    wall = time.perf_counter() - t0
    cpu, fun = cpu_stats(solver.stats())
    f_prod = float(out["f"])
    x_prod = np.clip(np.asarray(out["x"]).ravel(), lbx, ubx)
    rows.append(dict(solver="ipopt, production NLP", iterations=solver.stats()["iter_count"],
                     status=solver.stats()["return_status"], cpu=cpu, functions=fun, wall=wall, objective=f_prod,
                     n_x=nlp.n_x, n_g=len(lbg)))

    t0 = time.perf_counter()
    stage = StageNLP(nlp)
    build = time.perf_counter() - t0
    z0 = stage.lift(x0)
    lbz, ubz = stage.bounds(lbx, ubx)
    # check the restatement before timing it: at the start, the stage rows equal the production rows
    _, g_stage = stage.functions["nlp"](z0, p)
    _, g_prod = nlp.functions["nlp"](x0, p)
    g_stage, g_prod = np.asarray(g_stage).ravel(), np.asarray(g_prod).ravel()
    mapped = stage.prod_of_row >= 0
    mismatch = float(np.max(np.abs(g_stage[mapped] - g_prod[stage.prod_of_row[mapped]])))
    f_stage0 = float(stage.functions["nlp"](z0, p)[0])
    f_prod0 = float(nlp.functions["nlp"](x0, p)[0])
    if mismatch > 1e-9 or abs(f_stage0 - f_prod0) > 1e-9 * max(1.0, abs(f_prod0)):
        raise AssertionError(f"stage NLP differs from the production one at the start: rows {mismatch:.3g}, "
                             f"objective {f_stage0} vs {f_prod0}")
    # and its own rows (stage dynamics, midpoint defects) hold at the production optimum
    _, g_opt = stage.functions["nlp"](stage.lift(x_prod), p)
    defects = float(np.max(np.abs(np.asarray(g_opt).ravel()[~mapped])))
    if defects > 1e-6:
        raise AssertionError(f"the stage dynamics miss the production optimum by {defects:.3g}")

    def outcome(label, stats, z, wall, setup):
        cpu, fun = cpu_stats(stats)
        x = np.clip(stage.lower(z), lbx, ubx)
        f_back, g_back = (np.asarray(v).ravel() for v in nlp.functions["nlp"](x, p))
        violation = float(np.max(np.maximum(lbg - g_back, 0) + np.maximum(g_back - ubg, 0)))
        fatrop = stats.get("fatrop", {})
        search = fatrop.get("compute_sd_time")
        return dict(solver=label, iterations=int(stats["iter_count"]), status=str(stats["return_status"]), cpu=cpu,
                    functions=fun, search_direction=search, wall=wall, objective=float(f_back[0]),
                    violation=violation, setup=setup, restate=build, n_x=stage.n_z, n_g=stage.n_g)

    t0 = time.perf_counter()
    solver = ca.nlpsol("stage_ipopt", "ipopt", stage.functions["nlp"],
                       {"grad_f": stage.functions["grad_f"], "jac_g": stage.functions["jac_g"],
                        "hess_lag": stage.functions["hess_lag"], "print_time": False, "record_time": True, "ipopt": ipopt})
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = solver(x0=z0, p=p, lbx=lbz, ubx=ubz, lbg=stage.lbg, ubg=stage.ubg)
    z_opt = np.asarray(out["x"]).ravel()
    rows.append(outcome("ipopt, stage NLP", solver.stats(), z_opt, time.perf_counter() - t0, setup))

    # fatrop's interface takes no derivative functions: it differentiates the oracle itself, which does not
    # finish on the mapped MX graph (over 10 min at N = 20) and takes seconds once it is expanded to SX
    t0 = time.perf_counter()
    z_sym, p_sym = ca.MX.sym("z", stage.n_z), ca.MX.sym("p", len(p))
    f_sym, g_sym = stage.functions["nlp"](z_sym, p_sym)
    scale = ipopt.get("obj_scaling_factor", 1.0)
    oracle = ca.Function("nlp", [z_sym, p_sym], [scale * f_sym, g_sym], ["x", "p"], ["f", "g"]).expand()
    solvers = {budget: ca.nlpsol(f"stage_fatrop_{budget}", "fatrop", oracle,
                                 {"print_time": False, "record_time": True, "structure_detection": "manual",
                                  "N": stage.N, "nx": [stage.nx] * (stage.N + 1), "nu": [stage.nu] * stage.N + [0],
                                  "ng": stage.ng, "fatrop": {"print_level": 0, "tol": opts.tol, "max_iter": budget,
                                                             "mu_init": nlpmod.COLD_START_MU}})
               for budget in (FATROP_ITERATIONS, FATROP_TIMED)}
    setup = (time.perf_counter() - t0) / 2
    runs = (("fatrop, stage NLP, from the baseline", z0, FATROP_ITERATIONS),
            ("fatrop, stage NLP, from IPOPT's optimum", z_opt, FATROP_ITERATIONS),
            (f"fatrop, first {FATROP_TIMED} iterations", z0, FATROP_TIMED))  # its cost per iteration
    for label, start, budget in runs:
        kind, result = in_child(lambda start=start, budget=budget: _fatrop_solve(solvers[budget], start, p, lbz, ubz, stage),
                                FATROP_SECONDS)
        if kind != "done":
            status = {"timeout": f"no answer within {FATROP_SECONDS:g} s", "died": f"died (exit code {result})",
                      "error": f"error: {str(result).strip().splitlines()[-1]}"}[kind]
            rows.append(dict(solver=label, iterations=-1, status=status, cpu=np.nan,
                             functions=np.nan, search_direction=np.nan, wall=FATROP_SECONDS, objective=np.nan,
                             violation=np.nan, setup=setup, restate=build, n_x=stage.n_z, n_g=stage.n_g))
        else:
            stats, z, wall = result
            rows.append(outcome(label, stats, z, wall, setup))
    for r in rows:
        r.update(nodes=n, relative_objective=(r["objective"] - f_prod) / abs(f_prod))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="problems/case2_zigzag_offset.yaml")
    ap.add_argument("--nodes", type=int, nargs="+", default=[60, 100])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    best = {}
    with tempfile.TemporaryDirectory() as work:
        here = os.getcwd()
        os.chdir(work)  # fatrop's interface saves nlp_hess_l.casadi into the working directory
        try:
            for _ in range(args.repeat):
                for n in args.nodes:
                    for r in measure(ROOT / args.problem, n):
                        key = (n, r["solver"])
                        if key not in best or np.isnan(best[key]["cpu"]) or r["cpu"] < best[key]["cpu"]:
                            best[key] = r
        finally:
            os.chdir(here)
    print(f"{'N':>4} {'solver':40s} {'iter':>4} {'status':24s} {'CPU s':>7} {'fun s':>6} {'solver ms/it':>12} "
          f"{'objective':>10} {'rel. obj.':>9} {'violation':>9}")
    for (n, name), r in sorted(best.items(), key=lambda kv: (kv[0][0], kv[0][1] != "ipopt, production NLP", kv[0][1])):
        it = max(r["iterations"], 1)
        own = 1e3 * (r["cpu"] - r["functions"]) / it
        print(f"{n:4d} {name:40s} {r['iterations']:4d} {r['status'][:24]:24s} {r['cpu']:7.2f} {r['functions']:6.2f} "
              f"{own:12.1f} {r['objective']:10.6f} {r['relative_objective']:9.1e} {r.get('violation', 0.0):9.1e}")
    if not args.no_record:
        write_record("fatrop-trial", [{"title": f"{args.problem}, fastest of {args.repeat}", "rows": list(best.values())}])


if __name__ == "__main__":
    main()
