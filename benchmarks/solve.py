"""Optimizer cost against the number of collocation intervals on ``case2_zigzag_offset``, this checkout
beside another revision, measured in one run.

    python benchmarks/solve.py [--nodes 50 100 200 400] [--against REV] [--repeat 2] [--no-record]
    python benchmarks/solve.py --job [--against REV] [--repeat 2] [--no-record]
    python benchmarks/solve.py --arms [--nodes 60] [--repeat 2] [--no-record]
    python benchmarks/solve.py --whole [--against REV] [--cases case2-60 ...] [--compile-modes off wait background]

For each N: the NLP build with an empty cache (``build``), the build again from the cache (``cached``;
this checkout only), the solve from the baseline, IPOPT's iterations and status, the NLP objective
and, from the verified fine-grid plan, the torque objective w_J (P_J + ρ mean p_j) + w_W (P_W + ρ mean
p_w) (comparable across revisions, whose regularization terms differ), the largest joint and wheel
peaks and the seam error. With ``--against REV`` (a git revision: ``0035a89``, ``HEAD~3``) the same
measurement runs on REV in a temporary worktree, and the ratios REV / this are printed. Build and
solve times are the fastest of ``--repeat`` rounds over all N each (the machine is shared). Targets
(issue 10): at N = 100 build + solve >= 3x faster than 0035a89, torque objective within 0.5 %, seam
error <= 0.1 mm; t(400)/t(100) <= 4; every N reaches Solve_Succeeded.

``--job``: the four-seam job ``bracket_four_fillets`` (its multi-phase NLP built, and solved from every
seam optimized alone joined by ruckig transits; the time to make that start is shown apart) beside the
single seam of ``case2_zigzag_offset`` at the same total number of collocation intervals (issue 11).

``--whole``: the whole ``omniwmr-opt solve`` process (a subprocess each, cold cache and warm), per stage
(import, load, placement screen, baseline, NLP build, each start's solve, verification, writing, plots,
animation) for case 2 at N = 60 and 100, the quick-start command, a job and a 10 m seam, beside REV in
the same run (issue 25; how the stages are timed: :mod:`whole`).

Every run writes its rows to ``benchmarks/results/`` (:mod:`record`), unless ``--no-record``.
"""

from __future__ import annotations

import argparse
import inspect
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write_record  # noqa: E402
from revision import ROOT, current_name, emit, revision_name, run_worker, worktree  # noqa: E402

PROBLEM = "problems/case2_zigzag_offset.yaml"
ARMS = ("problems/ur5_zigzag.yaml", "problems/panda_zigzag.yaml")  # the same seam by a 6- and a 7-axis arm
JOB = "problems/bracket_four_fillets.yaml"


def measure_job(repeat: int = 1, job_path: Path = ROOT / JOB, problem_path: Path = ROOT / PROBLEM) -> None:
    """Worker: the four-seam job's build (uncached, and from the cache where the revision has one for jobs)
    and solve beside the single seam at the same interval count, for whichever ``omniwmr_opt`` is imported
    (the one-pipeline API, or the job NLP of the revisions before it)."""
    import numpy as np

    from omniwmr_opt.planners import baseline_plan
    from omniwmr_opt.planners.optimizer import PEAK_SPREAD, build_nlp, initial_guess, solve_nlp
    from omniwmr_opt.problem import load_job, load_problem

    try:  # one pipeline: the job's NLP is the NLP of a phase list, built once per structure and cached
        from omniwmr_opt.planners.multistart import seams_first_start
        from omniwmr_opt.planners.solving import start_transit_scales
        one_pipeline = True
    except ImportError:
        from omniwmr_opt.planners.jobs.nlp import build_job_nlp
        from omniwmr_opt.planners.jobs.optimizer import job_guess, seams_first_start, solve_job_nlp
        one_pipeline = False

    def torque_objective(plan, lim, weights):  # as planners.nlp.torque_objective, which older revisions lack
        pj, pw = np.abs(plan.tau_arm).max(0) / lim.joint_torque, np.abs(plan.tau_wheel).max(0) / lim.wheel_torque
        return float(weights[0] * (pj.max() + PEAK_SPREAD * pj.mean()) + weights[1] * (pw.max() + PEAK_SPREAD * pw.mean()))

    job = load_job(job_path)
    t0 = time.perf_counter()
    start, _ = seams_first_start(job, progress=False)
    start_time = time.perf_counter() - t0
    builds, cached, solves = [], [], []
    with tempfile.TemporaryDirectory() as cache:
        os.environ["OMNIWMR_OPT_CACHE"] = cache
        for _ in range(repeat):
            if one_pipeline:
                t0 = time.perf_counter()
                nlp = build_nlp(job, cache=False)
                builds.append(time.perf_counter() - t0)
                build_nlp(job)  # stores the entry
                t0 = time.perf_counter()
                nlp = build_nlp(job)
                cached.append(time.perf_counter() - t0)
                sol = solve_nlp(nlp, initial_guess(nlp, start, on_seam=True), progress=False,
                                transit_scales=start_transit_scales(nlp, start))
            else:
                q_guess, values, scales = job_guess(job, start, on_seam=True)
                t0 = time.perf_counter()
                nlp = build_job_nlp(job, q_guess, scales)
                builds.append(time.perf_counter() - t0)
                sol = solve_job_nlp(nlp, nlp.pack(values), progress=False)
            solves.append(sol.solve_time)
    n_job = sum(len(ph.nodes) - 1 for ph in nlp.phases)
    lim = job.limits
    w = job.solver.weights
    emit({"case": f"job {job.name} ({len(job.seams)} seams, {len(nlp.phases)} phases)", "nodes": n_job,
          "points": nlp.n_points, "start": start_time, "build": min(builds), "cached": min(cached) if cached else None,
          "solve": min(solves), "iterations": sol.iterations, "status": sol.status, "objective": sol.objective,
          "torque_objective": torque_objective(sol.job_plan.plan, lim, (w.joints, w.wheels)),
          "peak_joint": float(np.max(np.abs(sol.job_plan.plan.tau_arm) / lim.joint_torque))})
    problem = load_problem(problem_path)
    base = baseline_plan(problem)
    builds, solves = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        single = build_nlp(problem, n_intervals=n_job, cache=False)
        builds.append(time.perf_counter() - t0)
        sol = solve_nlp(single, initial_guess(single, base), progress=False)
        solves.append(sol.solve_time)
    w = problem.solver.weights
    emit({"case": f"single seam {problem.name}", "nodes": n_job, "points": len(single.times), "start": None,
          "build": min(builds), "cached": None, "solve": min(solves), "iterations": sol.iterations,
          "status": sol.status, "objective": sol.objective,
          "torque_objective": torque_objective(sol.plan, problem.limits, (w.joints, w.wheels)),
          "peak_joint": float(np.max(np.abs(sol.plan.tau_arm) / problem.limits.joint_torque))})


def cell(value: float | None, width: int = 7, digits: int = 2) -> str:
    """A table cell of a number that may be missing ("-")."""
    return f"{'-':>{width}s}" if value is None else f"{value:{width}.{digits}f}"


def job_table(title: str, rows: list[dict]) -> list[str]:
    """Print the job rows; returns the derived line (job against single seam)."""
    print(f"\n{title}")
    print(f"{'case':48s} {'N':>5s} {'points':>6s} {'start':>7s} {'build':>7s} {'cached':>7s} {'solve':>7s} {'iter':>5s} "
          f"{'objective':>10s} {'torque obj':>10s} {'joint':>7s}  status")
    for r in rows:
        print(f"{r['case']:48s} {r['nodes']:5d} {r['points']:6d} {cell(r['start'])} {r['build']:7.2f} "
              f"{cell(r.get('cached'))} {r['solve']:7.2f} "
              f"{r['iterations']:5d} {r['objective']:10.6f} {r['torque_objective']:10.6f} {r['peak_joint']:7.4f}  "
              f"{r['status']}")
    job, single = rows
    line = (f"{title}: job / single seam: build {job['build'] / single['build']:.2f}, solve "
            f"{job['solve'] / single['solve']:.2f}, per iteration "
            f"{job['solve'] / job['iterations'] / (single['solve'] / single['iterations']):.2f}")
    print(line)
    return [line]


def measure(problem_path: Path, nodes: list[int], repeat: int = 1) -> None:
    """Worker: one row per N, for whichever ``omniwmr_opt`` is imported; build and solve times are the
    fastest of ``repeat`` runs (IPOPT's path is deterministic: every run takes the same iterations)."""
    import numpy as np

    import omniwmr_opt
    from omniwmr_opt.planners import baseline_plan
    from omniwmr_opt.planners.baseline import seam_targets
    from omniwmr_opt.planners.optimizer import PEAK_SPREAD, build_nlp, initial_guess, solve_nlp
    from omniwmr_opt.problem import load_problem

    problem = load_problem(problem_path)
    base = baseline_plan(problem)
    params = inspect.signature(build_nlp).parameters
    kwargs = {"initial": base} if "initial" in params else {}
    has_cache = "cache" in params
    w, lim = problem.solver.weights, problem.limits
    # the sizes in turn, ``repeat`` rounds (50, 100, 200, 400, 50, ...): the shared machine's speed drifts
    # over minutes, and the repeats of one size back to back would all fall into one slow spell
    builds, solves, cpus, solutions = ({n: [] for n in nodes} for _ in range(4))
    for _ in range(repeat):
        for n in nodes:
            start, cpu = time.perf_counter(), time.process_time()
            nlp = build_nlp(problem, n_intervals=n, **kwargs, **({"cache": False} if has_cache else {}))
            builds[n].append(time.perf_counter() - start)
            solutions[n] = solve_nlp(nlp, initial_guess(nlp, base), progress=False)
            solves[n].append(solutions[n].solve_time)
            cpus[n].append(time.process_time() - cpu)  # all threads of this process: build, start, solve, verify
    for n in nodes:
        sol = solutions[n]
        built = min(builds[n])
        cached = None
        if has_cache:
            with tempfile.TemporaryDirectory() as tmp:
                os.environ["OMNIWMR_OPT_CACHE"] = tmp
                build_nlp(problem, n_intervals=n)  # stores the entry
                start = time.perf_counter()
                nlp = build_nlp(problem, n_intervals=n)
                cached = time.perf_counter() - start
                del os.environ["OMNIWMR_OPT_CACHE"]
        plan = sol.plan
        pj = np.abs(plan.tau_arm).max(0) / lim.joint_torque
        pw = np.abs(plan.tau_wheel).max(0) / lim.wheel_torque
        seam = np.linalg.norm(plan.ee - seam_targets(problem, plan.t)[0], axis=1).max()
        times = getattr(getattr(sol, "nlp", None), "times", None)
        emit({"nodes": n, "build": built, "cached": cached, "solve": min(solves[n]), "cpu": min(cpus[n]),
              "iterations": sol.iterations, "points": None if times is None else len(times),
              "status": sol.status, "objective": sol.objective,
              "torque_objective": w.joints * (pj.max() + PEAK_SPREAD * pj.mean())
              + w.wheels * (pw.max() + PEAK_SPREAD * pw.mean()),
              "peak_joint": pj.max(), "peak_wheel": pw.max(), "seam_mm": seam * 1e3,
              "package": str(Path(omniwmr_opt.__file__).parent)})


def table(name: str, rows: list[dict]) -> list[str]:
    """Print the rows and the t(400)/t(100) lines under them; returns those lines."""
    derived = []
    print(f"\n{name}")
    print(f"{'N':>5s} {'build':>7s} {'cached':>7s} {'solve':>7s} {'total':>7s} {'CPU':>7s} {'iter':>5s} {'objective':>10s} "
          f"{'torque obj':>10s} {'joint':>7s} {'wheel':>7s} {'seam mm':>8s}  status")
    for r in rows:
        print(f"{r['nodes']:5d} {r['build']:7.2f} {cell(r['cached'])} {r['solve']:7.2f} {r['build'] + r['solve']:7.2f} "
              f"{cell(r.get('cpu'))} "
              f"{r['iterations']:5d} {r['objective']:10.5f} {r['torque_objective']:10.5f} {r['peak_joint']:7.4f} "
              f"{r['peak_wheel']:7.4f} {r['seam_mm']:8.4f}  {r['status']}")
    by_n = {r["nodes"]: r for r in rows}
    if 100 in by_n and 400 in by_n:
        r100, r400 = by_n[100], by_n[400]
        total = (r400["build"] + r400["solve"]) / (r100["build"] + r100["solve"])
        line = f"t(400)/t(100) = {total:.2f} (build + solve, wall; target <= 4)"
        if r100.get("cpu") and r400.get("cpu"):
            line += f"; CPU time (build, start, solve, verification) {r400['cpu'] / r100['cpu']:.2f}"
        print(line)
        derived.append(f"{name}: {line}")
        # the ratio's two factors: what one iteration costs (linear work: about the points' ratio) and
        # how many iterations each size takes
        per_iteration = (r400["solve"] / r400["iterations"]) / (r100["solve"] / r100["iterations"])
        line = f"  solve time per iteration {per_iteration:.2f}, iterations {r400['iterations'] / r100['iterations']:.2f}"
        if r100.get("points") and r400.get("points"):
            line += f", collocation points {r400['points'] / r100['points']:.2f} ({r400['points']} / {r100['points']})"
        print(line)
        derived.append(f"{name}: {line.strip()}")
    return derived


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, nargs="+", default=DEFAULT_NODES)
    ap.add_argument("--against", metavar="REV", help="git revision to measure beside this checkout")
    ap.add_argument("--repeat", type=int, default=2,
                    help="runs per N; the fastest build and solve are kept (the machine is shared and noisy)")
    ap.add_argument("--job", action="store_true", help="the four-seam job beside a single seam of as many intervals")
    ap.add_argument("--arms", action="store_true",
                    help="the SCORBOT's case 2b beside the same seam by a UR5 and a Panda (time per IPOPT iteration)")
    ap.add_argument("--whole", action="store_true", help="the whole solve command per stage, cold and warm cache")
    ap.add_argument("--cases", nargs="+", help="with --whole: only these cases (case2-60 case2-100 quickstart job long)")
    ap.add_argument("--compile-modes", nargs="+", choices=("background", "wait", "off"),
                    help="with --whole: this checkout once per OMNIWMR_OPT_COMPILE mode (compiled derivatives)")
    ap.add_argument("cli_args", nargs="*", help=argparse.SUPPRESS)
    ap.add_argument("--no-record", action="store_true", help="do not write the run to benchmarks/results/")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--problem", type=Path, default=ROOT / PROBLEM, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.whole:
        import whole

        if args.worker:
            whole.worker(args.cli_args)
            return
        rows, sides = whole.measure(args.against, args.cases, args.repeat if "--repeat" in sys.argv else 1,
                                    args.compile_modes)
        sections, lines = whole.report(rows, sides)
        if not args.no_record:
            write_record("solve-whole", sections, lines)
        return
    if args.worker:
        if args.job:
            measure_job(args.repeat, args.problem.parent / Path(JOB).name, args.problem)
        else:
            measure(args.problem, args.nodes, args.repeat)
        return
    if args.arms:
        arms(args.nodes if args.nodes != DEFAULT_NODES else [60], args.repeat, not args.no_record)
        return
    if args.job:
        compare(["--job", "--repeat", str(args.repeat)], job_table, job_ratios, "solve-job", args.against,
                not args.no_record)
        return
    compare(["--nodes", *[str(n) for n in args.nodes], "--repeat", str(args.repeat)], table, size_ratios, "solve",
            args.against, not args.no_record)


def job_ratios(there: list[dict], here: list[dict], rev: str) -> list[dict]:
    ratios = [{"case": a["case"], "build": a["build"] / b["build"], "solve": a["solve"] / b["solve"],
               "iterations": a["iterations"] / b["iterations"], "objective": b["objective"] / a["objective"] - 1.0}
              for a, b in zip(there, here)]
    print(f"(objective: this / {rev} - 1)")
    for r in ratios:
        print(f"{r['case']:48s} build {r['build']:6.2f} solve {r['solve']:6.2f} iter {r['iterations']:6.2f} "
              f"objective {r['objective']:+.2e}")
    return ratios


def size_ratios(there: list[dict], here: list[dict], rev: str) -> list[dict]:
    ratios = [{"nodes": a["nodes"], "build": a["build"] / b["build"], "solve": a["solve"] / b["solve"],
               "total": (a["build"] + a["solve"]) / (b["build"] + b["solve"]), "iterations": a["iterations"] / b["iterations"],
               "torque_objective": a["torque_objective"] / b["torque_objective"]} for a, b in zip(there, here)]
    print(f"{'N':>5s} {'build':>7s} {'solve':>7s} {'total':>7s} {'iter':>6s} {'torque obj':>11s}")
    for r in ratios:
        print(f"{r['nodes']:5d} {r['build']:7.2f} {r['solve']:7.2f} {r['total']:7.2f} {r['iterations']:6.2f} "
              f"{r['torque_objective']:11.4f}")
    return ratios


DEFAULT_NODES = [50, 100, 200, 400]


def arms(nodes: list[int], repeat: int, write: bool) -> None:
    """This checkout: case 2b's seam welded by the SCORBOT, a UR5 and a Panda at each N; per arm, the solve
    time per IPOPT iteration against the SCORBOT's (issue 24: within 2x for a 6-axis arm at N = 60)."""
    common = ["--nodes", *[str(n) for n in nodes], "--repeat", str(repeat)]
    sections, derived, runs = [], [], {}
    for path in (PROBLEM, *ARMS):
        name = Path(path).stem
        runs[name] = run_worker(Path(__file__), [*common, "--problem", str(ROOT / path)], ROOT)
        derived += table(name, runs[name])
        sections.append({"title": name, "rows": runs[name]})
    scorbot = runs[Path(PROBLEM).stem]
    for name, rows in runs.items():
        for a, b in zip(rows, scorbot):
            per = (a["solve"] / a["iterations"]) / (b["solve"] / b["iterations"])
            line = f"N = {a['nodes']}: {name} / SCORBOT solve time per iteration {per:.2f} ({a['points']} points)"
            print(line)
            derived.append(line)
    if write:
        write_record("solve-arms", sections, derived)


def compare(worker_args: list[str], tabulate, ratios, record: str, against: str | None, write: bool) -> None:
    """Measure this checkout (a worker with ``worker_args``) and, with ``against``, that revision in a worktree
    in the same run; print each one's table (``tabulate``) and the ratios REV / this (``ratios``); record it."""
    name = f"this checkout ({current_name()})"
    here = run_worker(Path(__file__), worker_args, ROOT)
    sections, derived = [{"title": name, "rows": here}], tabulate(name, here)
    if against:
        with worktree(against) as tree:
            there = run_worker(Path(__file__), [*worker_args, "--problem", str(tree / PROBLEM)], tree)
        rev = revision_name(against)
        derived += tabulate(f"revision {rev}", there)
        title = f"ratios {rev} / this checkout (above 1: this checkout is faster or lower)"
        print(f"\n{title}")
        sections += [{"title": f"revision {rev}", "rows": there}, {"title": title, "rows": ratios(there, here, rev)}]
    if write:
        write_record(record, sections, derived)

if __name__ == "__main__":
    main()
