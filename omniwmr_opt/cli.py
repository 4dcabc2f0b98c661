"""Command-line interface: a thin layer over the Python API (every command is a few API calls).

Bad input ends with a one-line error naming the file and field, exit code 2, and nothing written;
an infeasible optimization ends with exit code 3.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import OmniWMRError


def _robot_and_mount(problem: str | None):
    from .model import default_robot_model
    from .problem import load_problem

    if problem is None:
        model = default_robot_model()
        return model, model.mount_offset
    prob = load_problem(problem)
    return prob.model, prob.mount_offset


def cmd_export_urdf(args) -> int:
    from .urdf import robot_urdf

    model, mount = _robot_and_mount(args.problem)
    text = robot_urdf(model, mount)
    Path(args.output).write_text(text)
    print(f"wrote {args.output} (mount offset {mount[0]:.3f}, {mount[1]:.3f} m)")
    return 0


def cmd_torques(args) -> int:
    from .plan import plan_from_motion
    from .trajectory import read_trajectory

    model, mount = _robot_and_mount(args.problem)
    motion = read_trajectory(args.trajectory)
    plan = plan_from_motion(model, motion.t, motion.q, motion.qd, motion.qdd, mount)
    plan.to_csv(args.output)
    peak = abs(plan.tau_arm).max(axis=0)
    print(f"wrote {args.output}: {len(plan.t)} samples over {plan.duration:.3f} s; "
          f"peak |tau| (N·m) " + ", ".join(f"q{i + 1} {v:.3f}" for i, v in enumerate(peak))
          + f"; peak |tau_w| {abs(plan.tau_wheel).max():.3f} N·m; min N_w {plan.normal_loads.min():.1f} N")
    return 0


def cmd_solve(args) -> int:
    from .problem import load_problem
    from .solve import results_directory, solve

    problem = load_problem(args.problem)
    planners = ("baseline",) if args.planner == "baseline" else (args.planner,)
    results = solve(problem, planners, out=args.out)
    for name, res in results.items():
        s = res.summary
        print(f"{problem.name} [{name}] -> {res.directory}: peak |tau|/limit joints {s['peak_joint_torque_normalized']:.3f}, "
              f"wheels {s['peak_wheel_torque_normalized']:.4f}; seam error max {s['seam_error_m']['max'] * 1e3:.3f} mm; "
              f"min normal load {s['min_normal_load']['N']:.1f} N; {len(s['limit_violations'])} limit violation(s)")
        for v in s["limit_violations"]:
            print(f"  violation: {v['text']}")
    print(f"results in {results_directory(problem, args.out)}")
    return 0


def cmd_check(args) -> int:
    from .problem import load_problem
    from .report.check import describe_problem

    print(describe_problem(load_problem(args.problem)))
    return 0


def cmd_reproduce(args) -> int:
    from .studies.paper import reproduce

    claims = reproduce(args.problems, args.out, progress=not args.quiet)
    for i, c in enumerate(claims, 1):
        print(f"{i}. [{c.verdict}] {c.claim}: paper {c.paper}; ours {c.ours}")
    print(f"wrote {Path(args.out) / 'README.md'}")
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="omniwmr-opt",
        description="Trajectory optimization for a SCORBOT ER-IV welding arm on a Mecanum platform.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("solve", help="plan a weld problem and write results/<name>/<planner>/")
    p.add_argument("problem", help="problem YAML (see problems/)")
    p.add_argument("--planner", choices=("baseline",), default="baseline",
                   help="baseline: the paper's IK + cubic-spline method")
    p.add_argument("--out", help="results folder (default results/<problem name>)")
    p.set_defaults(run=cmd_solve)

    p = sub.add_parser("check", help="validate a problem file and describe it without solving")
    p.add_argument("problem", help="problem YAML")
    p.set_defaults(run=cmd_check)

    p = sub.add_parser("reproduce", help="run the seed paper's cases and check its claims (results/paper/)")
    p.add_argument("--problems", default="problems", help="folder with the paper's problem files")
    p.add_argument("--out", default="results/paper", help="where to write README.md, claims.json, figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=cmd_reproduce)

    p = sub.add_parser("schema", help="print (or write) the JSON Schema of problem files")
    p.add_argument("-o", "--output", help="file to write (default: standard output)")
    p.set_defaults(run=cmd_schema)

    p = sub.add_parser("export-urdf", help="write the robot model as URDF (for Pinocchio, MuJoCo, RViz)")
    p.add_argument("problem", nargs="?", help="problem YAML naming the robot and mount offset (default model if omitted)")
    p.add_argument("-o", "--output", required=True, help="URDF file to write")
    p.set_defaults(run=cmd_export_urdf)

    p = sub.add_parser("torques", help="joint and wheel torques along a given trajectory (plan table CSV)")
    p.add_argument("trajectory", help="CSV with columns t, x, y, yaw, q1..q5 (optionally dx.., ddx..)")
    p.add_argument("--problem", help="problem YAML naming the robot and mount offset")
    p.add_argument("-o", "--output", required=True, help="plan table CSV to write")
    p.set_defaults(run=cmd_torques)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except OmniWMRError as exc:
        print(f"omniwmr-opt: error: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
