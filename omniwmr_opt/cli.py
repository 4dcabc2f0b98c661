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
    from .problem import load_robot_problem

    if problem is None:
        model = default_robot_model()
        return model, model.mount_offset
    _, model, mount = load_robot_problem(problem)
    return model, mount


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="omniwmr-opt",
        description="Trajectory optimization for a SCORBOT ER-IV welding arm on a Mecanum platform.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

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
