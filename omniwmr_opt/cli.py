"""Command-line interface: a thin layer over the Python API (every command is a few API calls).

Bad input ends with a one-line error naming the file and field, exit code 2, and nothing written;
an infeasible optimization ends with exit code 3.
"""

from __future__ import annotations

import argparse
import gc
import sys
from pathlib import Path

import numpy as np

from .errors import OmniWMRError


def _robot_and_mount(problem: str | None):
    from .model import default_robot_model
    from .problem import load_job

    if problem is None:
        model = default_robot_model()
        return model, model.mount_offset
    job = load_job(problem)  # a single seam or a job: the robot and mount are the file's
    return job.model, job.mount_offset


def cmd_export_urdf(args) -> int:
    from .urdf import robot_urdf

    model, mount = _robot_and_mount(args.problem)
    text = robot_urdf(model, mount)
    Path(args.output).write_text(text)
    print(f"wrote {args.output} (mount offset {mount[0]:.3f}, {mount[1]:.3f} m)")
    return 0


def _same_arm(path, n_joints: int, model, problem: str | None) -> None:
    """Refuse a table whose arm joints (q1..qn) are not the robot's, naming both (and --problem when the
    robot is the default one)."""
    if n_joints != model.arm.n_joints:
        hint = "" if problem else "; give --problem naming the robot it was made for"
        raise OmniWMRError(f"{path}: {n_joints} arm joints (q1..q{n_joints}), the robot {model.name} has "
                           f"{model.arm.n_joints}{hint}")


def cmd_torques(args) -> int:
    from .plan import plan_from_motion
    from .trajectory import read_trajectory

    model, mount = _robot_and_mount(args.problem)
    motion = read_trajectory(args.trajectory)
    _same_arm(args.trajectory, motion.q.shape[1] - 3, model, args.problem)
    plan = plan_from_motion(model, motion.t, motion.q, motion.qd, motion.qdd, mount)
    plan.to_csv(args.output)
    peak = abs(plan.tau_arm).max(axis=0)
    print(f"wrote {args.output}: {len(plan.t)} samples over {plan.duration:.3f} s; "
          f"peak |tau| (N·m) " + ", ".join(f"q{i + 1} {v:.3f}" for i, v in enumerate(peak))
          + f"; peak |tau_w| {abs(plan.tau_wheel).max():.3f} N·m; min N_w {plan.normal_loads.min():.1f} N")
    return 0


def _plans_to_show(paths: list[str], problem: str | None):
    """Plan tables by label (their folder names, e.g. baseline / optimized; else the file names), the
    robot model and the problem (None without ``--problem``)."""
    from .model import default_robot_model
    from .plan import plan_from_csv
    from .problem import load_job

    job = load_job(problem) if problem else None
    prob = None if job is None else job.seams[0] if job.single else job  # a job's scene draws all its seams
    folders = [Path(p).resolve().parent.parts for p in paths]
    # the shortest trailing part of the folder paths that tells the plans apart: optimized, or
    # case2_zigzag_offset/optimized beside case2_zigzag_free_mount/optimized
    for depth in range(1, max(len(f) for f in folders) + 1):
        labels = ["/".join(f[-depth:]) or Path(p).stem for f, p in zip(folders, paths)]
        if len(set(labels)) == len(labels):
            break
    else:
        labels = [f"plan {i + 1}" for i in range(len(paths))]  # the same file given twice
    plans = {label: plan_from_csv(path) for label, path in zip(labels, paths)}
    model = prob.model if prob else default_robot_model()
    for path, plan in zip(paths, plans.values()):
        _same_arm(path, plan.n_joints, model, problem)
    return plans, model, prob


def cmd_animate(args) -> int:
    from .report.animation import SUFFIXES, animate_plans

    if Path(args.output).suffix.lower() not in SUFFIXES:
        raise OmniWMRError(f"{args.output}: the clip must be one of {', '.join(SUFFIXES)}")
    if args.fps <= 0 or (args.speed is not None and args.speed <= 0):
        raise OmniWMRError(f"--fps and --speed must be positive, got {args.fps:g} and {args.speed}")
    plans, model, problem = _plans_to_show(args.plans, args.problem)
    path = animate_plans(plans, args.output, model, problem, fps=args.fps, speed=args.speed, progress=not args.quiet)
    print(f"wrote {path} ({', '.join(plans)}; {path.stat().st_size / 1e6:.2f} MB)")
    return 0


def cmd_view(args) -> int:
    from .report.viewer import write_plan_viewer

    if args.max_frames < 2:
        raise OmniWMRError(f"--max-frames must be at least 2, got {args.max_frames}")
    plans, model, problem = _plans_to_show(args.plans, args.problem)
    path = write_plan_viewer(plans, model, args.output, problem=problem, max_frames=args.max_frames,
                             title=problem.name if problem else "")
    print(f"wrote {path} ({', '.join(plans)}; {path.stat().st_size / 1e6:.2f} MB, opens from disk)")
    return 0


def print_warnings(summary: dict) -> None:
    """A planner summary's warning (optimized worse than the baseline) and its limit violations, one line each."""
    if not summary.get("baseline_check", {}).get("holds", True):
        print(f"  WARNING: {summary['baseline_check']['message']}")
    for v in summary["limit_violations"]:
        print(f"  violation: {v['text']}")


def plan_line(name: str, planner: str, s: dict, plan) -> str:
    """The console line of one planner's plan: a job's times and clearance, or a single seam's loads and mount;
    the peaks, seam error and violations of both."""
    if "seams" in s:  # a job of several seams
        return (f"{name} [{planner}]: cycle {s['cycle_time_s']:.2f} s (welding {s['welding_time_s']:.2f} s, transits "
                f"{s['transit_time_s']:.2f} s); peak |tau|/limit joints {s['peak_joint_torque_normalized']:.4f}, wheels "
                f"{s['peak_wheel_torque_normalized']:.4f}; seam error max {s['seam_error_m']['max'] * 1e3:.3f} mm; "
                f"torch clearance {'ok' if s['torch_clearance_ok'] else 'VIOLATED'}; "
                f"{len(s['limit_violations'])} limit violation(s)")
    return (f"{name} [{planner}]: peak |tau|/limit joints {s['peak_joint_torque_normalized']:.4f}, "
            f"wheels {s['peak_wheel_torque_normalized']:.4f}; seam error max {s['seam_error_m']['max'] * 1e3:.3f} mm; "
            f"min normal load {s['min_normal_load']['N']:.1f} N; mount {np.round(plan.mount_offset, 4).tolist()} m; "
            f"{len(s['limit_violations'])} limit violation(s)")


def cmd_solve(args) -> int:
    from .pool import prestart, worker_count

    if args.planner != "baseline":  # the optimizer's starts' workers start up while the problem is prepared
        prestart(worker_count(args.workers) - 1, "omniwmr_opt.planners.multistart")
    from .plan import plan_from_csv
    from .problem import load_job
    from .solve import results_directory, solve

    job = load_job(args.problem)
    if args.warm_start and not job.single:
        raise SystemExit(f"omniwmr-opt solve: error: --warm-start takes a single-seam plan; {job.name} has "
                         f"{len(job.seams)} seams")
    problem = job.seams[0] if job.single else job
    warm = plan_from_csv(args.warm_start) if args.warm_start else None
    results = solve(problem, args.planner, out=args.out, warm_start=warm, export_rate=args.export_rate,
                    progress=not args.quiet, verbose=args.verbose, workers=worker_count(args.workers))
    for name, res in results.items():
        s = res.summary
        if res.plan is None:
            print(f"{job.name} [{name}]: infeasible: {s['reason']}")
            continue
        print(plan_line(job.name, name, s, res.plan))
        if "solver" in s:
            sv = s["solver"]
            print(f"  solver: {sv['status']}, {sv['iterations']} iterations, {sv['time_s']:.1f} s; NLP built in "
                  f"{sv['build_time_s']:.2f} s (cache {sv['cache']})")
        starts = s.get("starts", ())
        for st in (st for st in starts if st.get("objective") is not None):
            print(f"  start {st['start']}: objective {st['objective']:.5f}, joints {st['peak_joint']:.4f}, "
                  f"{st['status']}{'  <- chosen' if st.get('chosen') else ''}")
        skipped = [st for st in starts if st.get("objective") is None]
        if skipped:
            print(f"  {len(skipped)} start(s) skipped (out of reach, inside the keep-out or pruned by the screen; "
                  f"reasons in summary.json and comparison.md)")
        print_warnings(s)
    print(f"results in {results_directory(problem, args.out)}")
    return 0


def cmd_check(args) -> int:
    from .problem import load_job
    from .report.check import describe_job

    print(describe_job(load_job(args.problem)))
    return 0


def cmd_reproduce(args) -> int:
    from .studies.paper import reproduce

    claims = reproduce(args.problems, args.out, progress=not args.quiet)
    for i, c in enumerate(claims, 1):
        print(f"{i}. [{c.verdict}] {c.claim}: paper {c.paper}; ours {c.ours}")
    print(f"wrote {Path(args.out) / 'README.md'}")
    return 0


def cmd_study(args) -> int:
    from .errors import ProblemError
    from .studies.design import mount_study, pareto_study, parse_range, run_study

    try:
        if args.study == "mount":
            study = mount_study(args.problem, parse_range(args.x, "x"), parse_range(args.y, "y") if args.y else None,
                                args.planner, args.out, args.starts)
        elif args.study == "speed":
            from .studies.speed import DEFAULT_SPEEDS, speed_study

            study = speed_study(args.problem, parse_range(args.speeds or DEFAULT_SPEEDS, "speeds"), args.spacing,
                                args.planner, args.nodes, args.out, simulate=args.simulate)
        else:
            study = pareto_study(args.problem, args.weights, args.out)
    except ValueError as exc:
        raise ProblemError(f"{args.problem}: {exc}") from None
    table = run_study(study, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
    ok = sum(1 for r in table.rows if r.get("success"))
    print(f"{len(table.rows)} points ({ok} solved) -> {study.out / 'points.csv'}; summary in {study.out / 'README.md'}")
    return 0


def cmd_cache(args) -> int:
    from .planners import nlp_cache

    if args.action == "clear":
        folder, size = nlp_cache.clear()
        print(f"cleared {folder} ({size / 1e6:.1f} MB)" if folder else "the NLP cache is off (OMNIWMR_OPT_CACHE=off)")
        return 0
    folder, entries, size = nlp_cache.usage()
    if folder is None:
        print("the NLP cache is off (OMNIWMR_OPT_CACHE=off)")
        return 0
    bound = nlp_cache.cache_bound()
    limit = f"of {nlp_cache.format_size(bound)}" if bound else "(no bound)"
    print(f"NLP cache: {folder}: {entries} problem structure(s), {nlp_cache.format_size(size)} {limit} "
          f"(the bound: {nlp_cache.SIZE_ENV}; least recently used evicted first)")
    return 0


def cmd_schema(args) -> int:
    import json

    from .problem import json_schema

    text = json.dumps(json_schema(), indent=2) + "\n"
    if args.output:
        Path(args.output).write_text(text)
        print(f"wrote {args.output}")
    else:
        print(text, end="")
    return 0


def cmd_simulate(args) -> int:
    from .problem import load_problem
    from .report.tracking import write_closed_loop
    from .simulation import CONTROLLERS, load_settings, read_plan_input, simulate_plan

    problem = load_problem(args.problem)
    settings = load_settings(args.settings)
    plan = read_plan_input(args.plan, problem)
    if args.duration is not None and args.duration <= 0:
        raise OmniWMRError(f"--duration must be positive, got {args.duration:g}")
    out = Path(args.output) if args.output else Path(args.plan).resolve().parent / "simulation"
    diverged = False
    for name in [args.controller] if args.controller else CONTROLLERS:
        result = simulate_plan(problem, plan, name, settings, duration=args.duration)
        s = write_closed_loop(problem, result, out / name, plan_path=str(args.plan))
        sat = sum(s["saturated_ticks"].values())
        line = (f"{problem.name} [{name}]: path accuracy max {s['path_accuracy_max_m'] * 1e3:.4f} mm, rms "
                f"{s['path_accuracy_rms_m'] * 1e3:.4f} mm (the plan's own: max {s['plan_path_accuracy_max_m'] * 1e3:.4f} "
                f"mm); tip off the plan's tip max {s['tip_tracking_error_m']['max'] * 1e3:.4f} mm; {sat} saturated "
                f"actuator-ticks; {s['ticks']} ticks in {result.wall_time_s:.1f} s -> {out / name}")
        if result.diverged:
            diverged = True
            line += f"\n  DIVERGED: {result.divergence} (simulation stopped; the numbers cover the run up to there)"
        print(line)
    return 4 if diverged else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="omniwmr-opt",
        description="Trajectory optimization for a welding arm (the SCORBOT ER-IV, or any serial arm from its "
                    "URDF) on a Mecanum platform.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("solve", help="plan a weld problem and write results/<name>/<planner>/")
    p.add_argument("problem", help="problem YAML (see problems/)")
    p.add_argument("--planner", choices=("baseline", "optimized", "both"), default="both",
                   help="baseline: the paper's IK + cubic-spline method; optimized: direct collocation (IPOPT); "
                        "both (default): the two and comparison.md")
    p.add_argument("--out", help="results folder (default results/<problem name>)")
    p.add_argument("--warm-start", metavar="PLAN.csv", help="start the optimizer from this plan table")
    p.add_argument("--export-rate", type=float, metavar="HZ",
                   help="also write the optimized trajectory resampled at HZ for a controller")
    p.add_argument("--verbose", action="store_true", help="the full IPOPT log")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--workers", type=int, help="processes the optimizer's starts are solved in at once (default: all "
                                               "cores; the same plan whatever their number)")
    p.set_defaults(run=cmd_solve)

    p = sub.add_parser("check", help="validate a problem file and describe it without solving")
    p.add_argument("problem", help="problem YAML")
    p.set_defaults(run=cmd_check)

    p = sub.add_parser("reproduce", help="run the seed paper's cases and check its claims (results/paper/)")
    p.add_argument("--problems", default="problems", help="folder with the paper's problem files")
    p.add_argument("--out", default="results/paper", help="where to write README.md, claims.json, figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=cmd_reproduce)

    p = sub.add_parser("study", help="design studies: mount-offset sweeps, joint/wheel Pareto fronts, welding speed")
    kinds = p.add_subparsers(dest="study", required=True, metavar="KIND")
    for kind, text in (("mount", "sweep the mount offset over a grid (results/<name>/study_mount/)"),
                       ("pareto", "sweep the joint/wheel weighting, mount free (results/<name>/study_pareto/)"),
                       ("speed", "weld faster and faster: at what speed does the platform's motion matter for the "
                                 "joint torques? (results/<name>/study_speed/)")):
        k = kinds.add_parser(kind, help=text)
        k.add_argument("problem", help="problem YAML")
        if kind == "mount":
            k.add_argument("--x", required=True, metavar="A:B:N", help="mount x from A to B in N steps (m)")
            k.add_argument("--y", metavar="A:B:N", help="mount y from A to B in N steps (m); default the problem's")
            k.add_argument("--planner", choices=("baseline", "optimized", "both"), default="optimized")
            k.add_argument("--starts", choices=("auto", "single"), default="auto",
                           help="auto (default): each chain begins at the best-screened basin (side, heading) and "
                                "neighbours' solutions are propagated until none improves a point; single: the given "
                                "platform path only, no propagation")
        elif kind == "speed":
            k.description = (
                "Speed factor s compresses every time law of the problem by s in time: duration / s (or travel_speed "
                "× s), max speed × s, max acceleration × s², max jerk × s³, for the seam and for the baseline's "
                "platform path alike (the optimizer's smoothness term is normalized by the torch tip's "
                "own acceleration, so it keeps its weight against the torque peaks at every s). Every path stays "
                "the same, every velocity scales with s, every acceleration with s²; s = 1 is the problem as given. "
                "At each speed the planners' torque peaks, the coupling "
                "share of each joint's peak (max|coupling part of τ| / max|τ|) and the smallest normal load are "
                "recorded in results/<name>/study_speed/ (points.csv, plots/speed.png); README.md says at which "
                "speed the coupling first reaches 15 % of a joint's peak.")
            k.add_argument("--speeds", metavar="A:B:N",
                           help="speed factors from A to B in N steps (default 1:100:13: with --spacing log, 1, 1.47, "
                                "2.15, ..., 10, ..., 100, each 10^(1/6) = 1.47 times the one before)")
            k.add_argument("--spacing", choices=("log", "linear"), default="log",
                           help="log (default): equal ratios between factors (the coupling grows as s², so a linear "
                                "grid spends its points where it is already large); linear: equal steps")
            k.add_argument("--planner", choices=("baseline", "optimized", "both"), default="both")
            k.add_argument("--nodes", type=int, metavar="N",
                           help="the optimizer's collocation intervals (default: the problem's solver.nodes)")
            k.add_argument("--simulate", action="store_true",
                           help="also run every plan in closed loop in MuJoCo under each controller (path accuracy "
                                "columns; README: up to which speed each holds the seam within ±0.5 mm)")
        else:
            k.add_argument("--weights", type=int, required=True, metavar="N", help="number of joint/wheel weightings")
        k.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
        k.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask distributed scheduler instead")
        k.add_argument("--out", help="study folder (default results/<name>/study_<kind>)")
        k.add_argument("--quiet", action="store_true", help="no progress bar")
        k.set_defaults(run=cmd_study)

    for name, text in (("animate", "the plan(s) in 3-D as a GIF or MP4 clip, side by side"),
                       ("view", "an interactive 3-D viewer of the plan(s): one HTML file that opens from disk")):
        p = sub.add_parser(name, help=text)
        p.add_argument("plans", nargs="+", metavar="PLAN.csv", help="plan tables (several: side by side, labelled "
                                                                   "by their folder names)")
        p.add_argument("--problem", help="problem YAML: adds the workpiece and the seam, and its limits")
        p.add_argument("-o", "--output", required=True, help="file to write (.gif or .mp4)" if name == "animate"
                       else "HTML file to write")
        if name == "animate":
            p.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
            p.add_argument("--speed", type=float, help="playback speed-up over real time (default: the longest "
                                                       "plan plays in at most 10 s)")
            p.add_argument("--quiet", action="store_true", help="no progress bar")
            p.set_defaults(run=cmd_animate)
        else:
            p.add_argument("--max-frames", type=int, default=200, help="time steps on the slider (default 200)")
            p.set_defaults(run=cmd_view)

    p = sub.add_parser("cache", help="where the built-NLP cache is, how big and its bound (info), or empty it (clear)")
    p.add_argument("action", choices=("info", "clear"), nargs="?", default="info")
    p.set_defaults(run=cmd_cache)

    p = sub.add_parser("schema", help="print (or write) the JSON Schema of problem files")
    p.add_argument("-o", "--output", help="file to write (default: standard output)")
    p.set_defaults(run=cmd_schema)

    p = sub.add_parser("export-urdf", help="write the robot model as URDF (for Pinocchio, MuJoCo, RViz)")
    p.add_argument("problem", nargs="?", help="problem YAML naming the robot and mount offset (default model if omitted)")
    p.add_argument("-o", "--output", required=True, help="URDF file to write")
    p.set_defaults(run=cmd_export_urdf)

    p = sub.add_parser("torques", help="joint and wheel torques along a given trajectory (plan table CSV)")
    p.add_argument("trajectory", help="CSV with columns t, x, y, yaw, q1..qn (n: the arm's joints, 5 for the "
                                      "SCORBOT; optionally dx.., ddx..)")
    p.add_argument("--problem", help="problem YAML naming the robot and mount offset")
    p.add_argument("-o", "--output", required=True, help="plan table CSV to write")
    p.set_defaults(run=cmd_torques)
    p = sub.add_parser("simulate", help="run a plan in closed loop in MuJoCo (tracking.csv, simulation.json, tracking.png)",
                       description="Execute a plan table in MuJoCo on the exported URDF under each controller "
                                   "(fixed-base: joint PD + fixed-base gravity; feedforward: the same PD + the plan's "
                                   "coupled torques; computed-torque: on the full coupled model) and report the torch "
                                   "tip's path accuracy against the seam. Exit code 4: a run diverged (reported, "
                                   "stopped early).")
    p.add_argument("plan", metavar="PLAN.csv", help="plan table (a trajectory CSV too, except for feedforward)")
    p.add_argument("--problem", required=True, help="problem YAML the plan was made for (robot, seam, limits)")
    p.add_argument("--controller", choices=("fixed-base", "feedforward", "computed-torque"),
                   help="one controller (default: all three)")
    p.add_argument("-o", "--output", metavar="DIR", help="folder of the results, one subfolder per controller "
                                                        "(default: simulation/ beside the plan)")
    p.add_argument("--settings", metavar="FILE.yaml", help="override the simulation settings and gains "
                                                          "(omniwmr_opt/simulation/defaults.yaml)")
    p.add_argument("--duration", type=float, metavar="S", help="simulate only the plan's first S seconds")
    p.set_defaults(run=cmd_simulate)
    return parser


RANGE_OPTIONS = ("--x", "--y")


def attach_range_values(argv: list[str]) -> list[str]:
    """``--x -0.2:0.2:5`` as ``--x=-0.2:0.2:5``: argparse takes a value that starts with a minus sign
    (and is not a plain number) for an option and stops with "expected one argument"."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in RANGE_OPTIONS and i + 1 < len(argv):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the command ``argv``. None: the program's own arguments, as the ``omniwmr-opt`` script runs it;
    the process is taken to exit next, so the garbage collector is frozen at the end (a caller that goes on
    should pass its list)."""
    args = build_parser().parse_args(attach_range_values(sys.argv[1:] if argv is None else list(argv)))
    try:
        return args.run(args)
    except OmniWMRError as exc:
        print(f"omniwmr-opt: error: {exc}", file=sys.stderr)
        return exc.exit_code
    finally:
        if argv is None:
            # the process exits next: the collector's passes over its whole heap at exit took 0.2 s of a
            # solve, and the objects left need no collecting (docs/decisions/0032-evaluation-compiled-when-it-pays.md)
            gc.freeze()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
